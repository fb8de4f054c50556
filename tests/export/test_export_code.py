"""The exported files themselves: warnings, constants, example, refusals, translator, CLI."""

import ctypes
import re
import subprocess

import numpy as np
import pytest

from l1coord import scenarios
from l1coord.cli import main
from l1coord.errors import ParameterTypeError, UnknownNameError, ValidationError
from l1coord.export import to_c
from l1coord.export._translate import ARRAY, REAL, ArrayArg, CTranslator
from l1coord.export.check import CFLAGS, c_compiler, compile_shared, replay
from l1coord.export.designs import scenario_design
from l1coord.framework import L1Tracker
from l1coord.l1 import L1OutputFeedback
from l1coord.l1.baselines import NominalController
from l1coord.l1.output_feedback import of_advance, of_control, of_init
from l1coord.models.agents import NonAffineAgent
from l1coord.sim.controller import AbstractController


def _ch2_controller(**kw):
    return scenario_design(scenarios.get("ch2-mimo").replace(**kw)).controller


def _pc_initializer(source: str) -> list[float]:
    body = source.split("_pc[L1C_NUM_PARAMS] = {", 1)[1].split("};", 1)[0]
    body = re.sub(r"/\*.*?\*/", "", body, flags=re.S)
    return [float(v.rstrip("f")) for v in body.replace("\n", " ").split(",") if v.strip()]


@pytest.mark.parametrize("precision", ["double", "float"])
def test_every_exported_file_compiles_without_warnings(tmp_path, precision):
    ex = to_c(_ch2_controller(), precision=precision)
    ex.write(tmp_path)
    cc = c_compiler()
    for flags in (["-O0"], ["-O2"]):
        proc = subprocess.run(
            [cc, *CFLAGS, *flags, "example_main.c", "l1c.c", "-o", "example", "-lm"],
            cwd=tmp_path,
            capture_output=True,
            text=True,
        )
        assert proc.returncode == 0, proc.stderr
        assert proc.stderr == ""


def test_the_constants_round_trip_to_the_packed_parameters():
    ctrl = _ch2_controller()
    ex = to_c(ctrl)
    pc = ctrl.pack(ctrl.T_s)
    assert _pc_initializer(ex.source) == pc.tolist()  # exact, every digit
    # each block is labelled from the layout, at its offset
    lay = ctrl.layout()
    for name, _ in lay.layout.params:
        sl = lay.param_slice(name)
        assert f"#define L1C_O_{name.upper()} {sl.start}" in ex.source
        assert f"/* {name}: shape {lay.param_shape(name)}, offset {sl.start}" in ex.source
    for name, *_ in lay.layout.state:
        assert f"#define L1C_S_{name.upper()} {lay.state_slice(name).start}" in ex.header
    fl = to_c(ctrl, precision="float")
    assert _pc_initializer(fl.source) == pc.astype(np.float32).astype(float).tolist()


def test_the_export_is_reproducible_and_documents_its_design():
    a = to_c(_ch2_controller(), design={"scenario": "ch2-mimo"})
    b = to_c(_ch2_controller(), design={"scenario": "ch2-mimo"})
    assert a.files == b.files
    from l1coord import __version__

    assert f"l1coord {__version__}" in a.source and f"l1coord {__version__}" in a.header
    assert "every h = 1e-05 s" in a.header and "T_s = 1e-05" in a.header
    assert "k = 80.0" in a.header and "B_m = [1 0; 0 5]" in a.header
    assert "scenario = 'ch2-mimo'" in a.header
    for text in a.files.values():  # standard library only, no allocation, no globals
        assert not re.search(r"\b(malloc|calloc|realloc|free)\s*\(", text)
    includes = set(re.findall(r"#include [<\"]([^>\"]+)[>\"]", "\n".join(a.files.values())))
    assert includes <= {"l1c.h", "math.h", "stdio.h"}
    statics = re.findall(r"^static (?!const|void|int|double|float)\S+", a.source, flags=re.M)
    assert statics == []
    assert not re.search(r"^(static )?(double|float|l1c_real) \w+(\[|\s*=|;)", a.source, re.M)


def test_the_example_main_replays_like_the_library(tmp_path):
    design = scenario_design(scenarios.get("ch2-mimo"))
    from l1coord.sim import simulate

    res = simulate(design.plant, design.controller, design.reference, t_final=2e-3, record_every=1)
    ex = to_c(design.controller)
    ex.write(tmp_path)
    cc = c_compiler()
    subprocess.run(
        [cc, *CFLAGS, "-O2", "example_main.c", "l1c.c", "-o", "example", "-lm"],
        cwd=tmp_path,
        check=True,
    )
    lines = "\n".join(
        " ".join(repr(float(v)) for v in np.concatenate([y, r])) for y, r in zip(res["y"], res["r"])
    )
    out = subprocess.run(
        ["./example"], cwd=tmp_path, input=lines, capture_output=True, text=True, check=True
    ).stdout
    u = np.array([[float(v) for v in ln.split()] for ln in out.strip().splitlines()])
    np.testing.assert_array_equal(u, res["u"])


def test_a_shared_library_exposes_init_and_step(tmp_path):
    ex = to_c(_ch2_controller(), prefix="ctl")
    lib = ctypes.CDLL(str(compile_shared(ex, tmp_path)))
    assert hasattr(lib, "ctl_init") and hasattr(lib, "ctl_step")
    assert (tmp_path / "ctl.h").is_file() and (tmp_path / "ctl.c").is_file()
    # y = r = 0 from rest: u stays 0 (the controller's fixed point); a step in r moves it
    zeros = np.zeros((5, 2))
    assert np.all(replay(ex, zeros, zeros) == 0.0)
    steps = replay(ex, zeros, np.ones((5, 2)))
    np.testing.assert_allclose(steps[0], [100.0, 20.0])  # B_m^-1 k_g r at t = 0


# ------------------------------------------------------------------ refusals
def test_an_unsupported_controller_type_is_refused():
    nom = NominalController(A_m=-np.eye(1), B_nom=np.eye(1), A_nom=np.zeros((1, 1)), T_s=1e-3)
    with pytest.raises(ParameterTypeError, match="argument 'controller'.*NominalController"):
        to_c(nom)
    with pytest.raises(ParameterTypeError, match="controller"):
        to_c("ch2-mimo")


def _user_sample(t, y, ref, pc, cs):
    for i in range(2):
        cs[i] = y[i]


class _UserKernelController(L1OutputFeedback):
    """A user's controller: the library's design, one kernel replaced by the user's."""

    def kernels(self):
        return self.layout().kernels(of_init, _user_sample, of_control, of_advance)


class _UserProtocolController(AbstractController):
    T_s = 1e-3
    n_inputs = 1
    n_ref = 1
    n_state = 1

    def kernels(self):
        return {}

    def pack(self, h):
        return np.zeros(1)

    def state_layout(self):
        return {}


def test_a_users_own_controller_kernel_is_refused():
    base = _ch2_controller()
    ctrl = _UserKernelController(A_m=base.A_m, B_m=base.B_m, W=base.W, k=base.k, T_s=base.T_s)
    with pytest.raises(ValidationError, match="'_user_sample'.*user's own function"):
        to_c(ctrl)
    with pytest.raises(ParameterTypeError, match="_UserProtocolController"):
        to_c(_UserProtocolController())


def test_a_non_finite_matrix_is_refused():
    # the filter gain overflows in the filter's discretisation
    base = _ch2_controller()
    with np.errstate(over="ignore", invalid="ignore"):
        ctrl = L1OutputFeedback(A_m=base.A_m, B_m=base.B_m, W=base.W, k=1e308, T_s=base.T_s)
        assert not np.all(np.isfinite(ctrl.pack(ctrl.T_s)))
        with pytest.raises(ValidationError, match="non-finite values in 'fa'"):
            to_c(ctrl)


def test_bad_arguments_are_refused():
    ctrl = _ch2_controller()
    with pytest.raises(ValidationError, match="argument 'precision'"):
        to_c(ctrl, precision="half")
    with pytest.raises(ParameterTypeError, match="argument 'prefix'"):
        to_c(ctrl, prefix="1bad-name")
    with pytest.raises(ValidationError, match="T_s"):
        to_c(ctrl, 3e-6)  # T_s = 1e-5 is not a multiple
    with pytest.raises(ParameterTypeError, match="argument 'agent'"):
        to_c(L1Tracker())
    with pytest.raises(ParameterTypeError, match="argument 'agent'"):
        to_c(ctrl, agent=NonAffineAgent())


# ------------------------------------------------------------------ translator
def _int_ops(t, y, ref, pc, cs):
    for i in range(y.shape[0]):
        a = i - 3
        cs[i] = float(a % 4) + 10.0 * float(a // 4) + y[i] / 3.0
        if not (a < 0 or i == 5):
            continue
        cs[i] += abs(-y[i]) * 2.0


def _unsupported(t, y, ref, pc, cs):
    k = 0
    while k < 3:
        k += 1
    cs[0] = y[0] ** 2


def _build(func, tmp_path, n=7):
    tr = CTranslator("double", "t", {}, lambda name, f: None)
    arr = [
        ("y", ARRAY, ArrayArg(str(n)), True),
        ("ref", ARRAY, ArrayArg("1"), True),
        ("pc", ARRAY, ArrayArg("1"), True),
        ("cs", ARRAY, ArrayArg(str(n)), False),
    ]
    body = tr.kernel(func, "kern", [("t", REAL, None, False), *arr], role="test kernel")
    src = "\n\n".join([*tr.int_helpers(), body])
    src += (
        "\n\nvoid run(const double *y, double *cs);\n"
        "void run(const double *y, double *cs)\n{\n    double z = 0.0;\n"
        "    kern(0.0, y, &z, &z, cs);\n}\n"
    )
    (tmp_path / "k.c").write_text("#include <math.h>\n" + src)
    lib = tmp_path / "libk.so"
    cmd = [c_compiler(), *CFLAGS, "-shared", "-fPIC", "k.c", "-o", str(lib), "-lm"]
    proc = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr + src
    return ctypes.CDLL(str(lib))


def test_translated_integer_and_branch_semantics_are_pythons(tmp_path):
    lib = _build(_int_ops, tmp_path)
    y = np.linspace(-1.3, 2.9, 7)
    cs = np.zeros(7)
    lib.run(ctypes.c_void_p(y.ctypes.data), ctypes.c_void_p(cs.ctypes.data))
    expected = np.zeros(7)
    _int_ops(0.0, y, None, None, expected)  # Python's floor // and % on negative values
    np.testing.assert_array_equal(cs, expected)


def test_an_untranslatable_kernel_is_refused():
    tr = CTranslator("double", "t", {}, lambda name, f: None)
    arr = [("y", ARRAY, ArrayArg("1"), True), ("ref", ARRAY, ArrayArg("1"), True)]
    arr += [("pc", ARRAY, ArrayArg("1"), True), ("cs", ARRAY, ArrayArg("1"), False)]
    with pytest.raises(ValidationError, match="cannot translate the statement While"):
        tr.kernel(_unsupported, "k", [("t", REAL, None, False), *arr], role="test kernel")


def test_a_kernel_writing_an_input_array_is_refused():
    def writes_y(t, y, ref, pc, cs):
        y[0] = 1.0

    tr = CTranslator("double", "t", {}, lambda name, f: None)
    arr = [("y", ARRAY, ArrayArg("1"), True), ("ref", ARRAY, ArrayArg("1"), True)]
    arr += [("pc", ARRAY, ArrayArg("1"), True), ("cs", ARRAY, ArrayArg("1"), False)]
    with pytest.raises(ValidationError, match="writes its input array 'y'"):
        tr.kernel(writes_y, "k", [("t", REAL, None, False), *arr], role="test kernel")


# ------------------------------------------------------------------ command line
def test_cli_exports_a_scenario(tmp_path, capsys):
    out = tmp_path / "c"
    assert main(["export", "c", "ch2-mimo", "--out", str(out), "--set", "k=60"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["example_main.c", "l1c.c", "l1c.h"]
    header = (out / "l1c.h").read_text()
    assert "k = 60.0" in header and "k (set) = 60.0" in header
    assert "wrote" in capsys.readouterr().out
    expected = to_c(_ch2_controller(k=60.0))
    assert _pc_initializer((out / "l1c.c").read_text()) == _pc_initializer(expected.source)


def test_cli_exports_from_a_config_file(tmp_path, capsys):
    cfg = tmp_path / "design.toml"
    cfg.write_text('scenario = "l1-state-feedback"\n[params]\nunmatched = "dc"\nK = 80.0\n')
    out = tmp_path / "c"
    code = main(["export", "c", str(cfg), "--out", str(out), "--precision", "float", "--json"])
    assert code == 0
    import json

    doc = json.loads(capsys.readouterr().out)
    assert doc["scenario"] == "l1-state-feedback" and doc["precision"] == "float"
    header = (out / "l1c.h").read_text()
    assert "typedef float l1c_real;" in header and "unmatched = 'dc'" in header
    assert "#define L1C_SAMPLE_STEPS 10" in header


def test_cli_refuses_what_it_cannot_export(tmp_path, capsys):
    assert main(["export", "c", "no-such-scenario", "--out", str(tmp_path)]) == 2
    assert "no-such-scenario" in capsys.readouterr().err
    assert main(["export", "c", "ch3-ltv-track", "--out", str(tmp_path)]) == 2
    assert "no single exportable controller" in capsys.readouterr().err
    cfg = tmp_path / "bad.toml"
    cfg.write_text("k = 80.0\n")
    assert main(["export", "c", str(cfg), "--out", str(tmp_path)]) == 2
    assert "key 'scenario'" in capsys.readouterr().err
    with pytest.raises(UnknownNameError):
        scenario_design(scenarios.get("ch3-ltv-track"))


def _shape_only(t, y, ref, pc, cs):
    for i in range(y.shape[0]):
        cs[i] = 2.0 * float(i)


def test_an_array_read_only_through_its_shape_compiles_without_warnings(tmp_path):
    lib = _build(_shape_only, tmp_path)
    y = np.zeros(7)
    cs = np.zeros(7)
    lib.run(ctypes.c_void_p(y.ctypes.data), ctypes.c_void_p(cs.ctypes.data))
    np.testing.assert_array_equal(cs, 2.0 * np.arange(7))


def test_the_closed_loop_check_refuses_a_mismatched_plant_or_reference():
    from l1coord.errors import ShapeError
    from l1coord.export.check import closed_loop
    from l1coord.models import Ch2MimoPlant
    from l1coord.references import Sinusoid

    ex = to_c(_ch2_controller())
    with pytest.raises(ShapeError, match="argument 'reference'"):
        closed_loop(ex, Ch2MimoPlant(), Sinusoid(size=3), t_final=1e-4)
    with pytest.raises(ShapeError, match="argument 'y'"):
        replay(ex, np.zeros((3, 1)), np.zeros((3, 2)))
