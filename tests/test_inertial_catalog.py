"""The catalog's `inertial` entry: signatures from the plant's regressor, consistent bodies
in every extended model, and a diagnosis of hidden inertial changes that names it."""

import numpy as np
import pytest

from cornerlab.diagnosis.catalog import effect_names, entry
from cornerlab.identification.inertial.catalog_entry import consistent_body
from cornerlab.identification.inertial.regressor import lumped_from_spatial, pseudo_inertia
from cornerlab.models.robot_params import load_robot


def test_inertial_is_in_the_catalog():
    assert "inertial" in effect_names()
    e = entry("inertial")
    assert e.channels == ("dynamics",) and e.shows_in == "torque"
    assert [p.name for p in e.params] == ["m", "hx", "hy", "hz", "Ixx", "Iyy", "Izz", "Ixy",
                                          "Ixz", "Iyz"]


def test_consistent_body_projects_only_impossible_bodies():
    """A physical body is returned unchanged; one with Ixx > Iyy + Izz (no mass
    distribution has it) moves to the nearest body whose pseudo-inertia is PSD."""
    link = load_robot("irb1600").links[2]
    alpha0 = lumped_from_spatial(link.mass, link.com, link.inertia)
    np.testing.assert_array_equal(consistent_body(alpha0, alpha0), alpha0)
    bad = alpha0.copy()
    bad[4] += 3.0  # Ixx about Bo far beyond Iyy + Izz
    assert np.linalg.eigvalsh(pseudo_inertia(bad)).min() < 0
    fixed = consistent_body(bad, alpha0)
    assert np.linalg.eigvalsh(pseudo_inertia(fixed)).min() >= -1e-7
    assert fixed[0] > 0
    # It moved toward the belief, not away.
    assert np.linalg.norm(fixed - alpha0) < np.linalg.norm(bad - alpha0)
    # Drake's own check accepts it (strictly inside, not on the PSD boundary).
    from pydrake.multibody.tree import RotationalInertia, SpatialInertia

    from cornerlab.identification.inertial.regressor import spatial_from_lumped

    m, c, inertia = spatial_from_lumped(fixed)
    ixx, iyy, izz, ixy, ixz, iyz = inertia
    SpatialInertia.MakeFromCentralInertia(m, c, RotationalInertia(ixx, iyy, izz, ixy, ixz,
                                                                  iyz))
    # A body a hair outside the boundary lands inside it too.
    rng = np.random.default_rng(0)
    for _ in range(20):
        nudged = consistent_body(fixed + rng.normal(0, 1e-9, 10), alpha0)
        m, c, inertia = spatial_from_lumped(nudged)
        SpatialInertia.MakeFromCentralInertia(m, c, RotationalInertia(*inertia))


def test_signatures_are_the_torque_of_a_changed_body_and_apply_writes_it():
    """Each body's signature X times the change of its lumped parameters is exactly the
    change of the plant's inverse dynamics (interval-meaned like the residual), and the
    signature's apply writes that body into the model file."""
    from types import SimpleNamespace

    from cornerlab.diagnosis.catalog import DynamicsContext
    from cornerlab.identification.inertial.catalog_entry import _signatures
    from cornerlab.identification.inertial.regressor import InertialRegressor
    from cornerlab.kinematics.dynamics import RobotDynamics

    belief = load_robot("irb1600")
    reg = InertialRegressor(belief)
    q, v, a = reg.random_states(12, seed=8)
    ctx = DynamicsContext(belief=belief, friction_belief=belief, q=q, v=v,
                          signals=[SimpleNamespace(q=q, qd=v, qdd=a)], nominal_torques=[])
    sigs = {s.joint: s for s in _signatures(ctx)}
    assert set(sigs) == {1, 2, 3, 4, 5, 6, None}  # six links and the payload
    changed = belief.copy()
    link = changed.links[2]
    link.mass *= 1.1
    link.com = [c + d for c, d in zip(link.com, [0.01, -0.015, 0.02], strict=True)]
    p = (lumped_from_spatial(link.mass, link.com, link.inertia)
         - lumped_from_spatial(*(getattr(belief.links[2], f)
                                 for f in ("mass", "com", "inertia"))))
    d0, d1 = RobotDynamics.from_params(belief), RobotDynamics.from_params(changed)
    dtau = np.array([d1.inverse_dynamics(*s) - d0.inverse_dynamics(*s)
                     for s in zip(q, v, a, strict=True)])
    dtau = 0.5 * (dtau + np.vstack([dtau[1:], dtau[-1:]]))
    np.testing.assert_allclose(sigs[3].X @ p, dtau, atol=1e-9 * np.abs(dtau).max())
    model = belief.copy()
    sigs[3].apply(model, p)
    assert model.links[2].mass == pytest.approx(link.mass)
    np.testing.assert_allclose(model.links[2].com, link.com, atol=1e-12)
    np.testing.assert_allclose(model.links[2].inertia, link.inertia, atol=1e-10)


@pytest.mark.slow  # a full diagnosis with its replays; the test above covers the entry
def test_diagnosis_names_inertial_for_a_heavier_link(tmp_path):
    """Link 3 heavier and its centre of mass moved, an off-axis payload (hidden robot
    file): the diagnosis of a sine run names `inertial` (not the payload mass plus a
    balancer the issue saw), every body of the extended model is physically consistent,
    and the held-out torque residual shrinks by >= 80 %."""
    from cornerlab.diagnosis.diagnose import diagnose
    from cornerlab.diagnosis.lab_twin import make_lab_data
    from cornerlab.identification.inertial.hidden import (
        HiddenInertialConfig,
        hidden_inertial_robot,
    )
    from cornerlab.models.robot_params import save_robot

    robot, _ = hidden_inertial_robot(load_robot("irb1600"), HiddenInertialConfig(seed=1))
    save_robot(robot, tmp_path / "hidden.yaml")
    run = make_lab_data("sine", [], tmp_path / "sine", seed=2,
                        hidden_robot=tmp_path / "hidden.yaml")
    report = diagnose([run], tmp_path / "diagnosis", progress=False)
    named = {c["effect"] for c in report["causes"]}
    assert "inertial" in named, report["causes"]
    assert report["gain"]["torque"] >= 0.8
    extended = load_robot(report["extended_model"])
    for link in [*extended.links, extended.tool]:
        alpha = lumped_from_spatial(link.mass, link.com, link.inertia)
        assert np.linalg.eigvalsh(pseudo_inertia(alpha)).min() >= -1e-7 * max(link.mass, 1.0)
