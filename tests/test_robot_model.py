"""Our NAO description: loading, published figures, forward kinematics, meshes, bad files."""

from __future__ import annotations

import json
import logging
import math
import re
import shutil
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

import robots
from robots import BasePose, RobotModelError, load_nao
from robots.nao import figures, generate

REFERENCE_URDF = Path(__file__).resolve().parents[2] / "shared" / "reference" / "nao_official_v50.urdf"
needs_reference = pytest.mark.skipif(
    not REFERENCE_URDF.is_file(),
    reason=f"official NAO URDF not present at {REFERENCE_URDF} (reference data outside the project)",
)

# Published figures (nao.md): arm segment offsets [m].
SHOULDER_L = np.array([0.0, 0.098, 0.1])
ELBOW_OFFSET_L = np.array([0.105, 0.015, 0.0])
WRIST_OFFSET = np.array([0.05595, 0.0, 0.0])
GRIPPER_OFFSET_L = np.array([0.05775, 0.0, -0.01231])
FOREARM_L = WRIST_OFFSET + GRIPPER_OFFSET_L  # elbow to gripper at the zero pose
ARM_L = ELBOW_OFFSET_L + WRIST_OFFSET + GRIPPER_OFFSET_L  # shoulder to gripper at the zero pose
STANDING_HEIGHT = 0.085 + 0.1 + 0.1029 + 0.04511  # hip, thigh, tibia, ankle-sole


@pytest.fixture(scope="module")
def nao():
    return load_nao()


def rot_y(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def configuration(nao, **angles):
    q = np.zeros(len(nao.joint_names))
    for name, angle in angles.items():
        q[nao.joint_names.index(name)] = angle
    return q


# Loading


def test_package_exports_resolve():
    assert {name: getattr(robots, name) for name in robots.__all__}
    assert robots.NAO_URDF.is_file()


def test_loads_in_yourdfpy_and_pinocchio_without_warnings(caplog, capfd):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with caplog.at_level(logging.WARNING):
            urdf = yourdfpy.URDF.load(str(robots.NAO_URDF))
            model = pin.buildModelFromUrdf(str(robots.NAO_URDF))
            # With mimic support, the right hip yaw-pitch and the fingers must follow
            # drivers Pinocchio has already visited.
            mimic_model = pin.buildModelFromUrdf(str(robots.NAO_URDF), mimic=True)
            load_nao()
    captured = capfd.readouterr()
    assert caplog.records == []
    assert captured.err == "" and captured.out == ""
    assert len(urdf.scene.geometry) == sum(len(link.visuals) for link in urdf.robot.links)
    assert mimic_model.nq == len(urdf.actuated_joint_names) == 25  # NAO H25: 25 degrees of freedom
    assert model.nq == 25 + 3  # without mimic support: RHipYawPitch and both finger joints are separate


def test_joints_follow_published_figures(nao):
    urdf = yourdfpy.URDF.load(str(robots.NAO_URDF), load_meshes=False, build_scene_graph=False)
    for figure in figures.JOINTS:
        joint = urdf.joint_map[figure.name]
        assert (joint.parent, joint.child) == (figure.parent, figure.child)
        np.testing.assert_allclose(joint.origin[:3, 3], figure.origin, atol=1e-12)
        np.testing.assert_allclose(joint.origin[:3, :3], np.eye(3), atol=1e-12)
        np.testing.assert_allclose(joint.axis, figure.axis, atol=1e-7)
        assert (joint.limit.lower, joint.limit.upper, joint.limit.velocity) == pytest.approx(
            (figure.lower, figure.upper, figure.velocity)
        )
    assert urdf.joint_map["RHipYawPitch"].mimic.joint == "LHipYawPitch"
    assert "RHipYawPitch" not in nao.joint_names
    # Spot checks against the published table itself.
    left_elbow_roll = nao.limits[nao.joint_names.index("LElbowRoll")]
    assert left_elbow_roll == pytest.approx([-1.54462, -0.0349066])
    assert nao.velocity_limits[nao.joint_names.index("LWristYaw")] == pytest.approx(24.6229)
    masses = {link.name: link.inertial.mass for link in urdf.robot.links if link.inertial is not None}
    assert masses["Head"] == pytest.approx(0.60533) and masses["LThigh"] == pytest.approx(0.38968)
    assert masses["r_wrist"] == pytest.approx(0.18533)
    for name in ("base_link", "torso", "l_gripper", "r_gripper", "l_wrist", "r_wrist", "l_sole", "r_sole", "gaze"):
        assert name in urdf.link_map


def test_generated_files_are_up_to_date(tmp_path):
    generate.generate(tmp_path)
    assert (tmp_path / "nao.urdf").read_text() == robots.NAO_URDF.read_text()
    committed = sorted(p.name for p in (robots.NAO_URDF.parent / "meshes").glob("*.stl"))
    assert sorted(p.name for p in (tmp_path / "meshes").glob("*.stl")) == committed


def test_meshes_are_small_relative_and_shape_a_nao(nao):
    text = robots.NAO_URDF.read_text()
    filenames = re.findall(r'filename="([^"]+)"', text)
    assert filenames and all(f.startswith("meshes/") for f in filenames)
    # viser names scene nodes after links and visuals alike: a clash would drop a frame.
    links = set(re.findall(r'<link name="([^"]+)"', text))
    assert links.isdisjoint(re.findall(r'<visual name="([^"]+)"', text))
    total = sum((robots.NAO_URDF.parent / f).stat().st_size for f in set(filenames))
    assert total < 1_000_000
    urdf = nao.visual_urdf()
    urdf.update_cfg(nao.to_cfg(nao.neutral()))
    low, high = urdf.scene.bounds
    # Root at the torso, standing_height above the soles; NAO is 0.574 m tall.
    assert low[2] == pytest.approx(-nao.standing_height, abs=1e-3)
    assert high[2] - low[2] == pytest.approx(0.574, abs=0.015)
    assert 0.25 < high[1] - low[1] < 0.40  # shoulder-to-shoulder with arms hanging
    for mesh in urdf.scene.geometry.values():
        assert mesh.is_watertight and mesh.volume > 0


def test_viser_loads_the_urdf_from_its_path(nao):
    viser = pytest.importorskip("viser")
    from viser.extras import ViserUrdf

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        view = ViserUrdf(server, nao.urdf_path)
        assert view.get_actuated_joint_names() == nao.joint_names
        assert len(view._meshes) == len(nao.visual_urdf().scene.geometry)
        view.update_cfg(nao.to_cfg(nao.neutral()))
    finally:
        server.stop()


# Configurations


def test_neutral_stands_inside_the_limits(nao):
    q = nao.neutral()
    assert nao.within_limits(q)
    assert not nao.within_limits(np.zeros(len(nao.joint_names)))  # elbow roll excludes 0
    assert nao.standing_height == pytest.approx(STANDING_HEIGHT, abs=1e-9)
    for sole in ("l_sole", "r_sole"):
        assert nao.frame_position(sole, q)[2] == pytest.approx(0.0, abs=1e-9)
    assert nao.frame_position("torso", q) == pytest.approx([0.0, 0.0, 0.333], abs=1e-3)
    for side in robots.SIDES:
        assert nao.hand_position(side, q)[2] < nao.frame_position("torso", q)[2] + 0.1  # below the shoulders


def test_cfg_dict_drives_yourdfpy_to_our_hand_positions(nao):
    urdf = yourdfpy.URDF.load(str(robots.NAO_URDF), load_meshes=False, build_scene_graph=True)
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform(nao.limits[:, 0], nao.limits[:, 1])
        cfg = nao.to_cfg(q)
        assert list(cfg) == list(nao.joint_names)
        urdf.update_cfg(cfg)
        for side, frame in (("left", "l_gripper"), ("right", "r_gripper")):
            in_torso = urdf.get_transform(frame, "torso")[:3, 3]
            np.testing.assert_allclose(nao.hand_position(side, q), in_torso + [0, 0, nao.standing_height], atol=1e-9)


# Forward kinematics from the published figures


def test_zero_pose_hand_position_by_hand(nao):
    q = np.zeros(len(nao.joint_names))
    expected = SHOULDER_L + ELBOW_OFFSET_L + WRIST_OFFSET + GRIPPER_OFFSET_L
    assert expected == pytest.approx([0.2187, 0.113, 0.08769])
    lift = np.array([0.0, 0.0, STANDING_HEIGHT])
    np.testing.assert_allclose(nao.hand_position("left", q), expected + lift, atol=1e-12)
    mirrored = expected * [1, -1, 1] + [0, 0, 0.01231 - 0.01213]  # the right gripper sits 0.01213 low
    np.testing.assert_allclose(nao.hand_position("right", q), mirrored + lift, atol=1e-12)
    np.testing.assert_allclose(nao.frame_position("l_wrist", q), SHOULDER_L + ELBOW_OFFSET_L + WRIST_OFFSET + lift)
    np.testing.assert_allclose(nao.frame_position("gaze", q), [0.05871, 0, 0.1265 + 0.06364 + STANDING_HEIGHT])


@pytest.mark.parametrize(
    "angles, expected",
    [
        # Shoulder pitch +90 deg: the arm hangs straight down.
        ({"LShoulderPitch": math.pi / 2}, SHOULDER_L + rot_y(math.pi / 2) @ ARM_L),
        # Shoulder roll +60 deg: the arm swings outwards.
        ({"LShoulderRoll": math.pi / 3}, SHOULDER_L + rot_z(math.pi / 3) @ ARM_L),
        # Elbow roll -90 deg: the forearm turns inwards about the elbow.
        ({"LElbowRoll": -math.pi / 2}, SHOULDER_L + ELBOW_OFFSET_L + rot_z(-math.pi / 2) @ FOREARM_L),
    ],
)
def test_hand_position_by_hand(nao, angles, expected):
    q = configuration(nao, **angles)
    np.testing.assert_allclose(nao.hand_position("left", q), expected + [0, 0, STANDING_HEIGHT], atol=1e-12)


def test_right_hip_follows_the_left(nao):
    q = configuration(nao, LHipYawPitch=-0.6)
    left, right = nao.frame_position("l_sole", q), nao.frame_position("r_sole", q)
    # The two yaw-pitch axes are mirror images, so the legs stay mirror images.
    np.testing.assert_allclose(right, left * [1, -1, 1], atol=1e-12)
    assert np.linalg.norm(left - nao.frame_position("l_sole", configuration(nao))) > 0.05


def test_each_arms_reduced_pinocchio_model_agrees_with_the_whole_body(nao):
    for side in ("left", "right"):
        arm = nao.arm_solver(side).arm
        assert isinstance(arm.model, pin.Model) and arm.model.nq == 5
        index = [nao.joint_names.index(name) for name in arm.joint_names]
        np.testing.assert_array_equal(np.column_stack([arm.lower, arm.upper]), nao.limits[index])
    rng = np.random.default_rng(4)
    for _ in range(200):
        q = rng.uniform(nao.limits[:, 0], nao.limits[:, 1])
        for side, frame in (("left", "l_gripper"), ("right", "r_gripper")):
            np.testing.assert_allclose(nao.hand_position(side, q), nao.frame_position(frame, q), atol=1e-12)


def test_base_pose_moves_and_turns_the_robot():
    nao = load_nao()
    q = nao.neutral()
    at_origin = nao.hand_position("left", q)
    nao.base_pose = BasePose(0.5, -0.2, math.pi / 2)
    expected = rot_z(math.pi / 2) @ at_origin + [0.5, -0.2, 0.0]
    np.testing.assert_allclose(nao.hand_position("left", q), expected, atol=1e-12)
    np.testing.assert_allclose(nao.frame_position("l_gripper", q), nao.hand_position("left", q), atol=1e-12)
    position, wxyz = nao.root_placement()
    np.testing.assert_allclose(position, [0.5, -0.2, STANDING_HEIGHT], atol=1e-12)
    np.testing.assert_allclose(wxyz, [math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)], atol=1e-12)
    # Walking 1 m forward while facing +y ends 1 m further along +y.
    moved = nao.base_pose.moved(forward=1.0, turn=math.pi)
    assert (moved.x, moved.y, abs(moved.yaw)) == pytest.approx((0.5, 0.8, math.pi / 2))
    with pytest.raises(ValueError, match="finite"):
        BasePose(float("nan"), 0.0, 0.0)


# The official description (reference data, never part of the project)


@needs_reference
def test_matches_the_official_nao_within_a_millimetre(nao):
    official = pin.buildModelFromUrdf(str(REFERENCE_URDF))
    official_data = official.createData()
    frames = ["l_gripper", "r_gripper", "LElbow", "RElbow", "l_wrist", "r_wrist", "l_sole", "r_sole", "gaze"]
    rng = np.random.default_rng(5)
    worst = 0.0
    for _ in range(500):
        q = rng.uniform(nao.limits[:, 0], nao.limits[:, 1])
        q_official = pin.neutral(official)
        angles = dict(zip(nao.joint_names, q), RHipYawPitch=q[nao.joint_names.index("LHipYawPitch")])
        for name, angle in angles.items():
            q_official[official.joints[official.getJointId(name)].idx_q] = angle
        pin.framesForwardKinematics(official, official_data, q_official)
        lift = np.array([0.0, 0.0, nao.standing_height])
        for frame in frames:
            theirs = official_data.oMf[official.getFrameId(frame)].translation + lift
            worst = max(worst, np.linalg.norm(nao.frame_position(frame, q) - theirs))
    assert worst < 1e-3


@needs_reference
def test_loads_another_description_through_package_dirs(tmp_path):
    text = REFERENCE_URDF.read_text()
    for uri in set(re.findall(r'filename="package://([^"]+)"', text)):
        (tmp_path / uri).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / uri).write_bytes(b"")  # stand-ins: the official meshes are not available
    with pytest.raises(RobotModelError, match="package dir"):
        load_nao(REFERENCE_URDF)
    official = load_nao(REFERENCE_URDF, package_dirs=[tmp_path])
    assert set(official.joint_names) == set(load_nao().joint_names)
    assert official.solve_ik("left", official.hand_position("left", official.neutral()) + [0.02, 0, 0]).reached
    with pytest.raises(RobotModelError, match="nao_official_v50.urdf"):
        official.visual_urdf()  # empty mesh files cannot be drawn: an error, not an invisible robot


# Bad files


def test_missing_file_is_a_clear_error(tmp_path):
    missing = tmp_path / "nowhere.urdf"
    with pytest.raises(RobotModelError, match=r"nowhere\.urdf: no such URDF file"):
        load_nao(missing)
    with pytest.raises(RobotModelError, match="is a directory, not a URDF file"):
        load_nao(tmp_path)


def test_malformed_file_is_a_clear_error(tmp_path):
    broken = tmp_path / "broken.urdf"
    broken.write_text("<robot name='x'><link name='a'></robot")
    with pytest.raises(RobotModelError, match=r"broken\.urdf: not valid XML \(.*line 1"):
        load_nao(broken)


def test_a_description_without_nao_frames_is_refused(tmp_path):
    other = tmp_path / "other.urdf"
    other.write_text("<robot name='box'><link name='base_link'/></robot>")
    with pytest.raises(RobotModelError, match="missing frame"):
        load_nao(other)


def test_an_arm_joint_that_is_not_a_bounded_revolute_one_is_refused(tmp_path):
    shutil.copytree(robots.NAO_URDF.parent / "meshes", tmp_path / "meshes")
    text = robots.NAO_URDF.read_text().replace('<joint name="LElbowYaw" type="revolute">',
                                               '<joint name="LElbowYaw" type="continuous">')
    (tmp_path / "nao.urdf").write_text(text)
    with pytest.raises(RobotModelError, match=r"nao\.urdf: left arm: arm joint 'LElbowYaw' is not a revolute joint"):
        load_nao(tmp_path / "nao.urdf")


def test_missing_meshes_are_an_error_not_an_invisible_robot(tmp_path):
    shutil.copy(robots.NAO_URDF, tmp_path / "nao.urdf")
    with pytest.raises(RobotModelError, match=r"visual mesh\(es\) not found"):
        load_nao(tmp_path / "nao.urdf")
    shutil.copytree(robots.NAO_URDF.parent / "meshes", tmp_path / "meshes")
    assert load_nao(tmp_path / "nao.urdf").joint_names == load_nao().joint_names


def test_trajectory_exports_as_json(nao):
    path = robots.front_loop(nao, radius=0.05, count=20)[:8]
    trajectory = nao.track("left", path)
    exported = json.loads(json.dumps(trajectory.to_dict()))
    assert exported["joint_names"] == list(nao.joint_names)
    assert np.array(exported["positions"]).shape == (8, len(nao.joint_names))
    assert len(exported["times"]) == len(exported["reached"]) == 8
