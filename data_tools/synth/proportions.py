"""Bodies unlike the template: a BVH scene's limbs made longer or shorter, its capsules fatter
or thinner per limb, hands reaching past the wrist, so that a skeleton fit and a track are tried
on subjects whose proportions mvcap's human template was not made from
(``mvcap synth bvh --proportions arms=1.2,legs=0.85,arms_radii=0.8,hands=0.08``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from checks.numbers import between, check
from data_tools.errors import CaptureError
from tracking.kinematics import joint_positions
from tracking.skeleton import Skeleton

# The bones each factor scales, named after their child joint (tracking.human).
LIMBS = {
    "arms": ("l_elbow", "l_hand", "r_elbow", "r_hand"),
    "legs": ("l_knee", "l_ankle", "r_knee", "r_ankle"),
    "torso": ("chest", "neck"),
}
_RANGE = between(0.5, 2.0)
_REACH = between(0.0, 0.25)


@dataclass(frozen=True)
class Proportions:
    """Factors on a body's proportions (1: the clip's own).

    Attributes:
        arms: the upper arms' and forearms' lengths; ``legs``: the thighs' and shins';
            ``torso``: the lower and upper torso's.
        radii: every capsule's radius; ``arms_radii``, ``legs_radii``, ``torso_radii``: the
            radii of those bones again (after ``radii``).
        hands: metres the forearm's capsule reaches past the hand joint (the palm's centre,
            where the truth puts the hand): 0, the arm ends there; 0.08, fingers.
    """

    arms: float = 1.0
    legs: float = 1.0
    torso: float = 1.0
    radii: float = 1.0
    arms_radii: float = 1.0
    legs_radii: float = 1.0
    torso_radii: float = 1.0
    hands: float = 0.0

    def __post_init__(self):
        factors = {name: _RANGE for name in self.__dataclass_fields__ if name != "hands"}
        check(self, CaptureError, hands=_REACH, **factors)

    @classmethod
    def parse(cls, text: str) -> Proportions:
        """``"arms=1.2,legs=0.85"`` (any of the attributes)."""
        values = {}
        for item in filter(None, (part.strip() for part in text.split(","))):
            name, _, value = item.partition("=")
            if name not in cls.__dataclass_fields__ or not value:
                raise CaptureError(
                    f"--proportions {text}: expected NAME=FACTOR items, NAME one of "
                    f"{', '.join(cls.__dataclass_fields__)} (e.g. arms=1.2,legs=0.85)"
                )
            try:
                values[name] = float(value)
            except ValueError:
                raise CaptureError(f"--proportions {text}: {value!r} is not a number") from None
        return cls(**values)

    def as_dict(self) -> dict:
        return asdict(self)

    def radius_factors(self, skeleton: Skeleton) -> np.ndarray:
        """``(B,)`` factor on each bone's capsule radius, in ``skeleton.bones`` order."""
        factors = np.full(len(skeleton.bones), self.radii)
        names = skeleton.bone_names
        for limb, joints in LIMBS.items():
            factors[[names.index(name) for name in joints]] *= getattr(self, f"{limb}_radii")
        return factors

    def reach(self, skeleton: Skeleton) -> np.ndarray:
        """``(B,)`` metres each capsule reaches past its bone's child joint (the hands)."""
        reach = np.zeros(len(skeleton.bones))
        reach[[skeleton.bone_names.index(name) for name in ("l_hand", "r_hand")]] = self.hands
        return reach

    def skeleton(self, skeleton: Skeleton) -> Skeleton:
        """``skeleton`` with each scaled bone's vector multiplied by its factor (the joints
        below it carried along), its lowest joint at the height it had."""
        scale = np.ones(skeleton.n_joints)
        for limb, joints in LIMBS.items():
            scale[[skeleton.index(name) for name in joints]] = getattr(self, limb)
        old = skeleton.positions
        moved = np.zeros_like(old)  # zero where every factor is 1: the clip's skeleton exactly
        for j, parent in enumerate(skeleton.parents):
            if parent >= 0:
                moved[j] = moved[parent] + (scale[j] - 1) * (old[j] - old[parent])
        new = old + moved
        new[:, 2] += old[:, 2].min() - new[:, 2].min()
        return Skeleton(skeleton.names, skeleton.parents, new)


def planted(clip: Skeleton, body: Skeleton, root: np.ndarray, world: np.ndarray) -> np.ndarray:
    """``(3,)`` metres: the root position that puts ``body``'s lowest joint, posed with the
    world rotations ``world`` ``(J, 3, 3)``, at the height of ``clip``'s lowest joint posed at
    ``root`` (a body with shorter legs, crouched or standing, keeps its feet on the clip's
    floor)."""
    low = joint_positions(clip, root, world)[:, 2].min()
    return root + [0.0, 0.0, low - joint_positions(body, root, world)[:, 2].min()]
