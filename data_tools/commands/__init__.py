"""One module per `mvcap` subcommand: `add_parser(subparsers)` and `run(args)`."""
