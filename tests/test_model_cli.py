"""`uvms model list | show | check`."""

from uvms.cli import main


def test_model_list_and_show(capsys):
    assert main(["model", "list"]) == 0
    assert "paper-uvms" in capsys.readouterr().out
    assert main(["model", "show", "paper-uvms"]) == 0
    out = capsys.readouterr().out
    assert "q5" in out and "M(0) diagonal" in out and "W - B = 0 N (neutral)" in out
    # rigid surge entry = total mass 224.5 kg (Table 1)
    assert "224.5" in out
    assert main(["model", "show", "paper-uvms", "--toml"]) == 0
    assert capsys.readouterr().out.startswith("# The UVMS of the paper")


def _write(tmp_path, body: str, urdf: str | None = None):
    p = tmp_path / "m.toml"
    p.write_text(
        'name = "m"\n[vehicle]\ndofs = "6dof"\nmass = 10.0\n'
        "inertia = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]\nbuoyancy = 98.1\n"
        "r_g = [0.0, 0.0, 0.02]\n" + body
    )
    if urdf is not None:
        (tmp_path / "arm.urdf").write_text(urdf)
    return str(p)


def test_model_check_thrusters_must_span_the_vehicle(tmp_path, capsys):
    thr = "".join(
        f'[[thrusters]]\nname = "T{k}"\nposition = {list(map(float, p))}\n'
        f"direction = {list(map(float, d))}\nf_min = -10.0\nf_max = 10.0\n"
        for k, (p, d) in enumerate(
            [((0.2, 0.1, 0), (1, 0, 0)), ((0.2, -0.1, 0), (1, 0, 0)), ((0, 0.2, 0.1), (0, 0, 1)),
             ((0, -0.2, 0.1), (0, 0, 1)), ((0.2, 0, 0.1), (0, 0, 1)), ((0, 0, 0), (0, 1, 0))]
        )
    )  # fmt: skip
    good = _write(tmp_path, thr)
    assert main(["model", "check", good]) == 0
    assert "ok: m: 6 DOFs" in capsys.readouterr().out
    sway = "direction = [0.0, 1.0, 0.0]"
    bad = _write(tmp_path, thr.replace(sway, "direction = [1.0, 0.0, 0.0]"))
    # as `uvms run` does (issue 20 item 9): fine for a scenario that leaves y uncontrolled,
    # so a warning naming the DOF and what a scenario must do, not a refusal
    assert main(["model", "check", bad]) == 0
    err = capsys.readouterr().err
    assert "warning:" in err and "DOF(s) y " in err and "uncontrolled" in err


def test_model_check_names_bad_urdf_joint(tmp_path, capsys):
    urdf = (
        '<robot name="a"><link name="r"/><link name="rod"/>'
        '<joint name="push_rod" type="prismatic"><parent link="r"/><child link="rod"/>'
        '<axis xyz="1 0 0"/><limit effort="1" lower="0" upper="1" velocity="1"/></joint></robot>'
    )
    f = _write(tmp_path, '[arm]\nurdf = "arm.urdf"\n', urdf)
    assert main(["model", "check", f]) == 2
    err = capsys.readouterr().err
    assert "push_rod" in err and "lock" in err
    f = _write(tmp_path, '[arm]\nurdf = "arm.urdf"\nlock = ["push_rod"]\n', urdf)
    assert main(["model", "check", f]) == 0
    assert main(["model", "check", str(tmp_path / "nope.toml")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_show_reports_righting_stiffness(tmp_path, capsys):
    f = _write(tmp_path, "")
    assert main(["model", "show", f]) == 0
    out = capsys.readouterr().out
    # z_g W - z_b B = 0.02 m * 98.1 N
    assert f"roll {0.02 * 98.1:.4g} N m/rad" in out
