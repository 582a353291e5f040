"""Small synthetic bodies for the tracker tests: paper-cg's three arms, meshed coarsely."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from data_tools.synth.body import CapsuleBody
from data_tools.synth.body import Pose as BodyPose
from data_tools.synth.paper_cg import make_paper_cg
from recon.mesh import Mesh
from tracking.model import SkinBoneModel, build_model
from tracking.observation import Observation
from tracking.pose import Pose, PoseSpace
from tracking.skeleton import Skeleton
from tracking.template import TemplateOptions

EDGE = 0.03  # metres: coarse meshes keep the tests fast
PAPER_MODEL = TemplateOptions(fit=False)


@dataclass
class Rig:
    """A body whose skeleton at ``reference`` builds the model, and a way to pose both."""

    body: CapsuleBody
    reference: BodyPose
    model: SkinBoneModel
    space: PoseSpace

    def body_pose(self, pose: Pose) -> BodyPose:
        """The body's pose for a tracker pose (rotations relative to the model's frame)."""
        return BodyPose(
            pose.root, np.einsum("jab,jbc->jac", pose.rotations, self.reference.rotations)
        )

    def surface(self, pose: Pose, edge: float = EDGE * 0.9) -> Mesh:
        """The true surface at ``pose``, sampled unlike the model (another edge)."""
        return self.body.surface_mesh(self.body_pose(pose), edge)

    @staticmethod
    def observe(mesh: Mesh, zncc: float = 0.9) -> Observation:
        """A mesh as an observation with the same ZNCC everywhere."""
        return Observation(mesh.vertices, mesh.normals, np.full(mesh.n_vertices, zncc))


def make_rig(frame: int) -> Rig:
    """paper-cg with the model built at ``frame`` (0: arms apart; 9: arms A and C touching)."""
    scene = make_paper_cg(n_cameras=2, resolution=(32, 24))
    body, reference = scene.body, scene.poses[frame]
    skeleton = Skeleton(body.skeleton.names, body.skeleton.parents, body.joints(reference))
    mesh = body.surface_mesh(reference, EDGE)
    # The paper's model, so that these tests of the tracker do not depend on the template fit
    # (tested on its own in test_template.py).
    model = build_model(skeleton, mesh.vertices, mesh.normals, mesh.faces, None, PAPER_MODEL)
    return Rig(body, reference, model, PoseSpace(skeleton))


@pytest.fixture(scope="session")
def apart() -> Rig:
    return make_rig(0)


@pytest.fixture(scope="session")
def touching() -> Rig:
    return make_rig(9)
