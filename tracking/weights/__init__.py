"""Weights of the data term's pairs (rho_c and rho_p of
docs/method.md): model observability from contact between parts (``contact``) and observation
reliability from photo-consistency (``reliability``)."""
