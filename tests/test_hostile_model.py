"""Issue 20, silently wrong physics and unclear messages of model files and URDFs."""

import os
import re
import shutil

import pytest

from uvms.cli import main
from uvms.model.files import builtin_path

MODEL = "bluerov2-heavy-alpha5"


def _err(capsys):
    cap = capsys.readouterr()
    assert "Traceback" not in cap.err
    return cap.err


@pytest.fixture
def model(tmp_path):
    """A copy of the BlueROV2 + Alpha 5 model file and its URDF: (toml path, urdf path)."""
    src = builtin_path(MODEL)
    shutil.copy(src, tmp_path / "m.toml")
    shutil.copytree(src.parent / "alpha5", tmp_path / "alpha5")
    return tmp_path / "m.toml", tmp_path / "alpha5" / "alpha5.urdf"


def _edit(path, old, new, count=1):
    text = path.read_text()
    assert old in text, old
    path.write_text(text.replace(old, new, count))


def _check(capsys, toml):
    code = main(["model", "check", str(toml)])
    return code, _err(capsys)


LINK_D_MASS = '<mass value="0.429"/>'
LINK_D_INERTIA = 'ixx="7.945e-04" iyy="7.945e-04" izz="8.580e-05" ixy="0" ixz="0" iyz="0"'


def test_the_copied_model_is_fine(model, capsys):
    assert _check(capsys, model[0])[0] == 0


# --- item 6: URDF inertial values --------------------------------------------


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "heavy", ""])
def test_a_non_finite_or_non_numeric_urdf_mass_is_refused(model, capsys, value):
    _edit(model[1], LINK_D_MASS, f'<mass value="{value}"/>')
    code, err = _check(capsys, model[0])
    assert code == 2
    assert "link 'link_d'" in err and repr(value) in err and "moves no mass" not in err


def test_show_never_lists_a_nan_mass_link_with_mass_zero(model, capsys):
    _edit(model[1], LINK_D_MASS, '<mass value="nan"/>')
    assert main(["model", "show", str(model[0])]) == 2
    assert "link 'link_d'" in _err(capsys)


def test_an_inertia_that_is_not_positive_definite_is_refused(model, capsys):
    _edit(model[1], LINK_D_INERTIA, 'ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="5e-4" ixz="0" iyz="0"')
    code, err = _check(capsys, model[0])
    assert code == 2 and "link 'link_d'" in err and "positive definite" in err and "-0.0004" in err


def test_an_inertia_breaking_the_triangle_inequality_is_refused(model, capsys):
    _edit(model[1], LINK_D_INERTIA, 'ixx="1e-4" iyy="1e-4" izz="5e-4" ixy="0" ixz="0" iyz="0"')
    code, err = _check(capsys, model[0])
    assert code == 2 and "link 'link_d'" in err and "triangle inequality" in err


# --- item 7: each fault its own diagnosis ------------------------------------


@pytest.mark.parametrize(
    ("old", "new", "needle"),
    [
        (LINK_D_MASS, '<mass value="-0.4"/>', "link 'link_d': <mass value='-0.4'> kg is negative"),
        (LINK_D_MASS, '<mass value="1e300"/>', "link 'link_d': <mass value='1e300'> kg is over"),
        ('<link name="ee_link"/>',
         '<link name="ee_link"><inertial><mass value="-5"/>'
         '<inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/></inertial></link>',
         "link 'ee_link': <mass value='-5'> kg is negative"),
        ('<axis xyz="0 1 0"/>\n    <limit lower="0.0" upper="3.8"',
         '<axis xyz="0 0 0"/>\n    <limit lower="0.0" upper="3.8"',
         "joint 'axis_d': <axis xyz='0 0 0'> is the zero vector"),
    ],
)  # fmt: skip
def test_each_fault_gets_its_own_message(model, capsys, old, new, needle):
    _edit(model[1], old, new)
    code, err = _check(capsys, model[0])
    assert code == 2 and needle in err, err
    assert "moves no mass" not in err


# --- item 8: drives naming unknown or locked joints ---------------------------


def test_a_drive_on_an_unknown_joint_is_refused_with_a_suggestion(model, capsys):
    _edit(model[0], 'joint = "axis_e"', 'joint = "Axis_E"')
    code, err = _check(capsys, model[0])
    assert code == 2 and "'Axis_E'" in err and "Did you mean 'axis_e'?" in err


def test_a_drive_on_a_locked_joint_is_refused(model, capsys):
    text = model[0].read_text() + '\n[[drives]]\njoint = "axis_a"\ntorque_limit = 3.0\n'
    model[0].write_text(text)
    code, err = _check(capsys, model[0])
    assert code == 2 and "'axis_a' is locked" in err


# --- item 9: check and run agree ----------------------------------------------


def test_a_huge_thruster_direction_is_the_same_direction_for_check_and_run(model, capsys):
    from uvms.model import load

    text = model[0].read_text()
    first = re.search(r"direction = \[[^\]]*\]", text).group(0)
    import numpy as np

    ref = load(str(model[0])).thruster_matrix()
    vec = [float(v) for v in first.split("[")[1].rstrip("]").split(",")]
    big = "direction = [" + ", ".join(f"{v * 1e300:g}" if v else "0.0" for v in vec) + "]"
    _edit(model[0], first, big)
    assert _check(capsys, model[0])[0] == 0
    np.testing.assert_allclose(load(str(model[0])).thruster_matrix(), ref, atol=1e-12)


def test_check_accepts_what_run_accepts_without_roll_pitch_authority(tmp_path, capsys):
    """A 6-DOF vehicle whose thrusters cannot roll or pitch: check says ok with a warning
    (a scenario must leave phi, theta uncontrolled), as run does."""
    from uvms.model import load

    thr = "".join(
        f'[[thrusters]]\nname = "T{k}"\nposition = {list(map(float, p))}\n'
        f"direction = {list(map(float, d))}\nf_min = -10.0\nf_max = 10.0\n"
        for k, (p, d) in enumerate(
            [((0.2, 0.1, 0), (1, 0, 0)), ((0.2, -0.1, 0), (1, 0, 0)), ((0, 0, 0), (0, 0, 1)),
             ((0, 0, 0), (0, 1, 0)), ((0.3, 0, 0), (0, 1, 0))]
        )
    )  # fmt: skip
    p = tmp_path / "m.toml"
    p.write_text('name = "m"\n[vehicle]\ndofs = "6dof"\nmass = 10.0\n'
                 "inertia = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]\nbuoyancy = 98.1\n"
                 "r_g = [0.0, 0.0, 0.02]\n" + thr)  # fmt: skip
    code, err = _check(capsys, p)
    assert code == 0 and "phi, theta" in err and "uncontrolled" in err
    assert load(str(p)).unactuated_dofs([1, 1, 1, 0, 0, 1]) == []


# --- item 10: strict types and physical bounds ---------------------------------


@pytest.mark.parametrize(
    ("old", "new", "needle"),
    [
        ("mass = 13.5 ", 'mass = "13.5" ', "vehicle.mass"),
        ("water_density = 1000.0", "water_density = 1e-300", "water_density"),
        ("gravity = 9.82", "gravity = 1e300", "gravity"),
        ("displaced_volume = 0.0134", "displaced_volume = 1e6", "displaced_volume"),
    ],
)
def test_model_files_use_strict_types_and_physical_bounds(model, capsys, old, new, needle):
    _edit(model[0], old, new)
    code, err = _check(capsys, model[0])
    assert code == 2 and needle in err, err


def test_a_huge_added_mass_is_refused(model, capsys):
    text = model[0].read_text()
    m = re.search(r"added_mass = \[\s*\[([^,\]]+)", text)
    _edit(model[0], m.group(0), m.group(0).replace(m.group(1), "1e300"))
    code, err = _check(capsys, model[0])
    assert code == 2 and "vehicle.added_mass[0][0]" in err


# --- item 12: URDF cylinders, encodings ---------------------------------------

CYL = '<geometry><cylinder radius="0.020" length="0.145"/></geometry>'


@pytest.mark.parametrize(
    ("new", "needle"),
    [
        ('<geometry><cylinder length="0.145"/></geometry>', "radius is missing"),
        ('<geometry><cylinder radius="big" length="0.145"/></geometry>', "radius = 'big'"),
        ('<geometry><cylinder radius="-0.02" length="0.145"/></geometry>', "radius = '-0.02'"),
        ('<geometry><cylinder radius="0.02" length="0"/></geometry>', "length = '0'"),
        ('<geometry><cylinder radius="1e200" length="0.145"/></geometry>', "radius = '1e200'"),
    ],
)
def test_bad_urdf_cylinders_are_one_message(model, capsys, new, needle):
    _edit(model[1], CYL, new)
    code, err = _check(capsys, model[0])
    assert code == 2 and "link 'link_d'" in err and needle in err, err


def test_a_two_number_cylinder_origin_is_one_message(model, capsys):
    _edit(model[1], '<origin xyz="-0.02 0 -0.0725" rpy="0 0 0"/>\n      ' + CYL,
          '<origin xyz="-0.02 0" rpy="0 0 0"/>\n      ' + CYL)  # fmt: skip
    code, err = _check(capsys, model[0])
    assert code == 2 and "link 'link_d'" in err and "three numbers" in err


@pytest.mark.parametrize("which", ["toml", "urdf"])
def test_non_utf8_model_files_are_one_message(model, capsys, which):
    p = model[0] if which == "toml" else model[1]
    mark = b"# " if which == "toml" else b"<!-- "
    p.write_bytes(p.read_bytes().replace(mark, mark + b"\xff\xfe ", 1))
    code, err = _check(capsys, model[0])
    assert code == 2 and "not UTF-8" in err and p.name in err


# --- item 13: only regular files of a sane size --------------------------------


def test_a_device_as_urdf_is_refused_before_reading(model, capsys):
    _edit(model[0], 'urdf = "alpha5/alpha5.urdf"', 'urdf = "/dev/zero"')
    code, err = _check(capsys, model[0])
    assert code == 2 and "not a regular file" in err and "output.every" not in err


def test_a_fifo_as_urdf_is_refused_without_hanging(model, capsys):
    fifo = model[0].parent / "arm.fifo"
    os.mkfifo(fifo)
    _edit(model[0], 'urdf = "alpha5/alpha5.urdf"', 'urdf = "arm.fifo"')
    code, err = _check(capsys, model[0])  # would block forever in open() before
    assert code == 2 and "FIFO" in err


def test_a_huge_urdf_is_refused_before_reading(model, capsys, monkeypatch):
    import uvms.io

    monkeypatch.setattr(uvms.io, "MAX_INPUT_BYTES", 1000)
    monkeypatch.setattr(uvms.io.read_input_text, "__kwdefaults__", {"limit": 1000})
    code, err = _check(capsys, model[0])
    assert code == 2 and "MiB uvms reads" in err


# --- item 15: one message, identifiers ----------------------------------------


def test_urdfdom_stderr_never_reaches_the_terminal(model, capfd):
    # a joint whose child link does not exist: urdfdom prints 'Error: ...' on C++ stderr
    _edit(model[1], '<child link="link_c"/>', '<child link="no_such_link"/>')
    code = main(["model", "check", str(model[0])])
    cap = capfd.readouterr()
    assert code == 2
    assert cap.err.count("\n") == 1 and cap.err.startswith("uvms: error:"), cap.err
    assert "/project/" not in cap.err


@pytest.mark.parametrize("bad", ['""', '"1x"', '"a b"', '"<b>x</b>"'])
def test_dof_names_must_be_identifiers(model, capsys, bad):
    _edit(
        model[0],
        'base_link = "base_link"',
        f'base_link = "base_link"\njoint_names = {{ axis_e = {bad} }}',
    )
    code, err = _check(capsys, model[0])
    assert code == 2 and "is not an identifier" in err
