"""User kernels at the edges: result sizes, exceptions, size constants, script globals,
the loop cache key, and the modes of generated files."""

import math
import os
import pathlib
import stat
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numba import float64

from l1coord.errors import CompilationError, KernelError, L1CoordError, ParameterTypeError
from l1coord.l1 import L1OutputFeedback
from l1coord.models import Plant
from l1coord.references import Constant
from l1coord.sim import simulate
from l1coord.sim.codegen import Kernel, compile_loop, diagnose

SRC = str(pathlib.Path(__file__).resolve().parents[2] / "src")


def _env(**extra) -> dict:
    """The suite's environment (its cache directories) with this worktree's sources first."""
    env = dict(os.environ)
    env["PYTHONPATH"] = SRC + os.pathsep + env.get("PYTHONPATH", "")
    env.update(extra)
    return env


def _script(text: str) -> str:
    """A script's source: ``text`` dedented, ``@PLANT_TEMPLATE@`` replaced by
    :data:`PLANT_TEMPLATE` (the loop of one plant call)."""
    return textwrap.dedent(text).replace("@PLANT_TEMPLATE@", repr(PLANT_TEMPLATE))


def _python(cwd, args: list, env: dict, timeout: float = 600) -> str:
    """The standard output of ``python ARGS`` run in ``cwd``, which must exit with 0."""
    proc = subprocess.run(
        [sys.executable, *args],
        check=False,
        capture_output=True,
        text=True,
        env=env,
        timeout=timeout,
        cwd=cwd,
    )
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def _ctrl(n=1):
    return L1OutputFeedback(A_m=-np.eye(n), B_m=np.eye(n), W=-np.eye(n), k=10.0, T_s=1e-3)


# -- result sizes: one plain-Python trial call before anything compiles -----------------------


def sized_return(t, x, u, p):
    """Returns int(p[0]) derivatives, whatever n_states is."""
    return np.zeros(int(p[0])) - x[0] + u[0]


def writes_at(t, x, u, p, dx):
    """Writes every derivative, then one more at index int(p[0])."""
    for i in range(dx.shape[0]):
        dx[i] = -x[i]
    dx[int(p[0])] = u[0]


def writes_too_few(t, x, u, p, dx):
    dx[0] = -x[0]


@pytest.mark.parametrize("length", [1, 3])
def test_return_form_plant_of_the_wrong_length_is_refused(length):
    plant = Plant(f=sized_return, n_states=2, n_inputs=1, output=(0,), params=[length])
    with pytest.raises(
        KernelError,
        match=r"plant function 'sized_return' must return 2 "
        rf"values .*shape \({length},\)",
    ):
        simulate(plant, _ctrl(), Constant([1.0]), t_final=0.01)


def test_inplace_plant_writing_past_its_output_is_refused():
    plant = Plant(f=writes_at, n_states=2, n_inputs=1, output=(0,), params=[2.0])
    with pytest.raises(
        KernelError,
        match=r"plant function 'writes_at' indexed past the end "
        r".*dx \(n_states = 2\) has 2 elements.*IndexError",
    ):
        simulate(plant, _ctrl(), Constant([1.0]), t_final=0.01)


def test_inplace_plant_leaving_derivatives_unwritten_is_refused():
    plant = Plant(f=writes_too_few, n_states=3, n_inputs=1, output=(0,))
    with pytest.raises(KernelError, match=r"'writes_too_few' did not write dx\[1, 2\]"):
        simulate(plant, _ctrl(), Constant([1.0]), t_final=0.01)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n=st.integers(1, 4), data=st.data())
def test_any_wrong_size_is_a_named_error_never_a_result(n, data):
    """Return form: any length other than n_states; in place: any index past the output."""
    inplace = data.draw(st.booleans(), label="in place")
    if inplace:
        where = data.draw(st.integers(n, n + 5), label="index written")
        plant = Plant(f=writes_at, n_states=n, n_inputs=1, output=(0,), params=[where])
        name = "writes_at"
    else:
        length = data.draw(st.integers(0, 7).filter(lambda k: k != n), label="length")
        plant = Plant(f=sized_return, n_states=n, n_inputs=1, output=(0,), params=[length])
        name = "sized_return"
    with pytest.raises(KernelError, match=f"plant function '{name}'"):
        simulate(plant, _ctrl(), Constant([1.0]), t_final=0.01)


def agent_too_short(t, x, u, p):
    return np.concatenate((x[2:4], -x[2:4] + u))[:3]


def test_user_agent_of_the_wrong_length_is_refused():
    from l1coord.cooperative import Consensus
    from l1coord.framework import Framework, L1Tracker, simulate_framework
    from l1coord.graphs import cycle
    from l1coord.models.agents import UserAgent

    agents = [
        UserAgent(f=agent_too_short, dim=2, nominal=(-np.eye(2), np.eye(2))) for _ in range(3)
    ]
    fw = Framework(
        law=Consensus(gamma=1.0),
        topology=cycle(3),
        agents=agents,
        tracker=L1Tracker(a_m=-10.0, k=100.0, T_s=1e-3),
        q0=np.arange(6.0).reshape(3, 2),
        p0=np.zeros((3, 2)),
    )
    with pytest.raises(
        KernelError,
        match=r"agent function 'agent_too_short' must return 4 "
        r"values",
    ):
        simulate_framework(fw, t_final=0.01, h=1e-3)


# -- exceptions raised while the compiled loop runs ------------------------------------------


def late_failure(t, x, u, p):
    """Fine at t = 0; after t = 2.5 ms divides by zero (p[0] = 1) or grows (p[0] = 2)."""
    if t > 0.0025:
        if p[0] == 1.0:
            return np.array([x[0] / 0.0])
        return np.array([-x[0], 0.0])
    return np.array([-x[0] + u[0]])


@pytest.mark.parametrize(
    "mode, error", [(1.0, "ZeroDivisionError"), (2.0, "returned a number of values other than 1")]
)
def test_failure_inside_the_compiled_loop_names_the_kernel(mode, error):
    plant = Plant(f=late_failure, n_states=1, n_inputs=1, output=(0,), params=[mode])
    with pytest.raises(KernelError, match=rf"plant function 'late_failure'.*{error}") as info:
        simulate(plant, _ctrl(), Constant([1.0]), t_final=0.01)
    assert "between t = 0 and 0.01 s" in str(info.value)


def zero_division_at_start(t, x, u, p):
    return np.array([1.0 / float(x[0])])


def test_exception_in_the_trial_call_is_a_named_error():
    plant = Plant(f=zero_division_at_start, n_states=1, n_inputs=1, output=(0,))
    with pytest.raises(
        KernelError,
        match="plant function 'zero_division_at_start' raised "
        "ZeroDivisionError in a trial call at t = 0",
    ):
        simulate(plant, _ctrl(), Constant([1.0]), t_final=0.01)


# -- size constants baked into a copy of a kernel ----------------------------------------------


def _header_sizes(pc):
    return int(pc[0]), int(pc[1])


def user_control(t, y, ref, pc, cs, u):
    """-1.5 per unit of m, doubled when m is redefined in the loop: -3.0 for pc = [1, 1]."""
    m, nr = _header_sizes(pc)
    g = 0.0
    for _ in range(nr):
        g = -1.5
        if t >= 0.0:
            m = 2
            g = g * 1.0
        g = g * m
    u[0] = g


def user_control_lone(t, y, ref, pc, cs, u):
    """As user_control, with the reassignment alone in its block."""
    m, nr = _header_sizes(pc)
    g = 0.0
    for _ in range(nr):
        g = -1.5
        if t >= 0.0:
            m = 2
        g = g * m
    u[0] = g


PLANT_TEMPLATE = """
@njit(cache=True)
def run(t, x, u, p, out):
    plant_f(t, x, u, p, out)
    return out[0]
"""

CONTROL_TEMPLATE = """
@njit(cache=True)
def run(t, y, ref, pc, cs, u):
    ctrl_control(t, y, ref, pc, cs, u)
    return u[0]
"""


@pytest.mark.parametrize("func", [user_control, user_control_lone])
def test_size_constants_keep_user_assignments_of_the_same_name(func):
    pc, u = np.array([1.0, 1.0]), np.zeros(1)
    func(0.0, np.zeros(1), np.zeros(1), pc, np.zeros(1), u)
    assert u[0] == -3.0  # plain Python
    kern = Kernel(func, role="user control law", constants={"m": 1, "nr": 1})
    mod = compile_loop(CONTROL_TEMPLATE, {"ctrl_control": kern}, name="test_constants")
    assert mod.run(0.0, np.zeros(1), np.zeros(1), pc, np.zeros(1), np.zeros(1)) == -3.0
    # the size read itself became literals: a header of other sizes no longer changes them
    assert "m = 1\n" in pathlib.Path(mod.__file__).read_text()


# -- a compiled kernel: another generated module's function, bound as it is ---------------------


def scaled_plant(t, x, u, p, dx):
    dx[0] = p[0] * x[0] + u[0]


CALLER_TEMPLATE = """
@njit(cache=True)
def run(t, x, u, p, out):
    return 2.0 * twice(t, x, u, p, out)
"""


def test_compiled_kernel_is_the_other_modules_function_not_a_copy():
    owner = compile_loop(
        PLANT_TEMPLATE, {"plant_f": Kernel(scaled_plant)}, name="test_shared_owner"
    )
    kern = Kernel(owner.run, role="shared step", compiled=True)
    caller = compile_loop(CALLER_TEMPLATE, {"twice": kern}, name="test_shared_caller")
    assert caller.twice.__wrapped__ is owner.run  # one function: compiled once per process
    # the caller's name keys how the call is declared (its machine code depends on it)
    from l1coord.sim._extern import SOURCE_KEY

    assert SOURCE_KEY in pathlib.Path(caller.__file__).read_text()
    x, p, u = np.array([3.0]), np.array([-0.5]), np.array([0.25])
    assert caller.run(0.0, x, u, p, np.zeros(1)) == 2.0 * (-0.5 * 3.0 + 0.25)
    # the owner's name (a digest of its source) keys the caller: another owner, another loop
    other = compile_loop(
        PLANT_TEMPLATE.replace("out[0]\n", "out[0] + 0.0\n"),
        {"plant_f": Kernel(scaled_plant)},
        name="test_shared_owner",
    )
    again = compile_loop(
        CALLER_TEMPLATE,
        {"twice": Kernel(other.run, role="shared step", compiled=True)},
        name="test_shared_caller",
    )
    assert again.__name__ != caller.__name__ and again.twice.__wrapped__ is other.run


def test_a_linked_compiled_kernel_is_bound_as_it_is_and_needs_compiled():
    owner = compile_loop(
        PLANT_TEMPLATE, {"plant_f": Kernel(scaled_plant)}, name="test_shared_owner"
    )
    kern = Kernel(owner.run, role="shared step", compiled=True, linked=True)
    caller = compile_loop(CALLER_TEMPLATE, {"twice": kern}, name="test_shared_caller")
    assert caller.twice is owner.run
    x, p, u = np.array([3.0]), np.array([-0.5]), np.array([0.25])
    assert caller.run(0.0, x, u, p, np.zeros(1)) == 2.0 * (-0.5 * 3.0 + 0.25)
    with pytest.raises(ParameterTypeError, match="argument 'linked': expected True only"):
        Kernel(scaled_plant, linked=True)


def test_compiled_kernel_must_come_from_a_generated_module():
    with pytest.raises(
        ParameterTypeError, match="argument 'func': expected a function of a module built"
    ):
        Kernel(scaled_plant, compiled=True)
    owner = compile_loop(
        PLANT_TEMPLATE, {"plant_f": Kernel(scaled_plant)}, name="test_shared_owner"
    )
    with pytest.raises(ParameterTypeError, match="a compiled kernel without constants"):
        Kernel(owner.run, compiled=True, constants={"m": 1})


# -- diagnose: the real cause for return-form functions ----------------------------------------


def _plain_python_helper(v):
    return v


def calls_plain_python(t, x, u, p):
    return np.array([_plain_python_helper(x[0])])


def test_diagnose_compiles_return_form_functions_with_their_own_signature():
    v = float64[::1]
    why = diagnose(
        {"plant_f": Kernel(calls_plain_python, returns=4, role="plant function")},
        {"plant_f": (float64, v, v, v, v)},
    )
    assert why is not None and "plant function 'calls_plain_python'" in why
    assert "Signature mismatch" not in why
    assert "_plain_python_helper" in why


# -- scripts: a function defined in __main__ sees the script's globals ---------------------

SCRIPT_GLOBALS = """
import numpy as np
from math import sin
from numba import njit
from l1coord.sim.codegen import Kernel, compile_loop

GAIN = 3.0
OFFSET = np.array([0.25])


@njit
def helper(v):
    return GAIN * v


def plant(t, x, u, p):
    return np.array([-x[0] + helper(u[0]) + sin(x[0]) + OFFSET[0]])


TEMPLATE = @PLANT_TEMPLATE@
x, u, p = np.array([0.5]), np.array([2.0]), np.zeros(0)
mod = compile_loop(TEMPLATE, {"plant_f": Kernel(plant, returns=4)}, name="script")
print(repr(float(mod.run(0.0, x, u, p, np.zeros(1)))), repr(float(plant(0.0, x, u, p)[0])))
"""


def test_script_function_sees_the_script_globals(tmp_path):
    script = tmp_path / "script_globals.py"
    script.write_text(_script(SCRIPT_GLOBALS))
    compiled, plain = (float(v) for v in _python(tmp_path, [str(script)], _env()).split())
    assert compiled == pytest.approx(plain, rel=1e-15, abs=0)
    assert plain == pytest.approx(-0.5 + 3.0 * 2.0 + math.sin(0.5) + 0.25, rel=1e-15, abs=0)


# -- the cache key: a helper module edited between two processes -----------------------------

HELPER_V1 = """
import numpy as np
from numba import njit

SCALE = 2.0
TABLE = np.linspace(0.0, 1.0, 3) * SCALE


@njit
def gain(v):
    return SCALE * v + TABLE[1]
"""

USER_PLANT = """
import numpy as np
import stale_helper


def plant(t, x, u, p):
    return np.array([-x[0] + stale_helper.gain(u[0])])
"""

RUN = """
import numpy as np
from l1coord.l1 import L1OutputFeedback
from l1coord.models import Plant
from l1coord.references import Constant
from l1coord.sim import simulate
from stale_plant import plant

res = simulate(Plant(f=plant, n_states=1, n_inputs=1, output=(0,)),
               L1OutputFeedback(A_m=-np.eye(1), B_m=np.eye(1), W=-np.eye(1), k=10.0, T_s=1e-3),
               Constant([1.0]), t_final=0.005)
print(repr(float(res["x"][-1, 0])))
"""


def test_a_helper_edited_between_processes_is_recompiled(tmp_path):
    """The user's plant (an importable module) calls an njit helper of another module; the
    helper's constant changes between two runs that share the cache directories."""
    (tmp_path / "stale_plant.py").write_text(textwrap.dedent(USER_PLANT))
    (tmp_path / "run.py").write_text(textwrap.dedent(RUN))
    helper = tmp_path / "stale_helper.py"

    def run(**env):
        return float(_python(tmp_path, ["run.py"], _env(**env), timeout=900).split()[-1])

    helper.write_text(textwrap.dedent(HELPER_V1))
    first = run()
    # the edit keeps the file's size, so only its content tells the versions apart
    helper.write_text(textwrap.dedent(HELPER_V1).replace("SCALE = 2.0", "SCALE = 5.0"))
    second = run()
    fresh = run(
        L1COORD_CACHE_DIR=str(tmp_path / "fresh_loops"),
        NUMBA_CACHE_DIR=str(tmp_path / "fresh_numba"),
    )
    assert second == fresh
    assert second != first


class _Gains:
    k = 2.0


_GAINS = _Gains()


def reads_an_object(t, x, u, p):
    return np.array([-x[0] + _GAINS.k * u[0]])


def test_a_global_that_cannot_be_keyed_is_refused():
    with pytest.raises(
        CompilationError,
        match=r"plant function 'reads_an_object' reads the "
        r"global '_GAINS', a _Gains",
    ):
        compile_loop(
            CONTROL_TEMPLATE,
            {"plant_f": Kernel(reads_an_object, returns=4, role="plant function")},
            name="unkeyed",
        )


def test_key_follows_global_values_and_helper_code():
    from l1coord.sim._depkey import dependency_digest

    scope = {"np": np, "C": 1.0}
    exec("def f(t, x, u, p):\n    return np.array([C * x[0]])\n", scope)  # noqa: S102
    first = dependency_digest(scope["f"], "f")
    assert dependency_digest(scope["f"], "f") == first
    scope["C"] = 2.0
    assert dependency_digest(scope["f"], "f") != first
    scope["C"] = np.array([1.0])
    a = dependency_digest(scope["f"], "f")
    scope["C"][0] = 1.5
    assert dependency_digest(scope["f"], "f") != a


def test_a_helper_global_changed_after_its_compile_is_refused():
    """Numba froze the old value into the compiled helper: a new loop would carry it."""
    import types

    helpers = types.ModuleType("l1c_test_inprocess_helpers")
    code = "from numba import njit\nSCALE = 2.0\n\n@njit\ndef gain(v):\n    return SCALE * v\n"
    exec(code, helpers.__dict__)  # noqa: S102

    def plant(t, x, u, p, dx):
        dx[0] = helpers.gain(x[0])

    template = PLANT_TEMPLATE
    mod = compile_loop(
        template, {"plant_f": Kernel(plant, role="plant function")}, name="test_inprocess"
    )
    assert mod.run(0.0, np.ones(1), np.zeros(1), np.zeros(0), np.zeros(1)) == 2.0
    helpers.SCALE = 3.0
    with pytest.raises(
        CompilationError,
        match="'helpers.gain', whose code or globals changed after Numba compiled it",
    ):
        compile_loop(
            template, {"plant_f": Kernel(plant, role="plant function")}, name="test_inprocess"
        )


DYNAMIC_HELPER_SCRIPT = """
import sys
import types
import numpy as np
from l1coord.sim.codegen import Kernel, compile_loop

if sys.argv[1] == "dynamic":  # a module made at run time, not in sys.modules
    helpers = types.ModuleType("l1c_dynamic_helpers")
    code = "from numba import njit\\nSCALE = 2.0\\n@njit\\ndef gain(v):\\n    return SCALE * v\\n"
    exec(code, helpers.__dict__)
else:
    import l1c_file_helpers as helpers


def plant(t, x, u, p, dx):
    dx[0] = helpers.gain(x[0])


TEMPLATE = @PLANT_TEMPLATE@
OUTER = '''
@njit(cache=True)
def outer(x):
    return 2.0 * inner(0.0, x, np.zeros(1), np.zeros(0), np.zeros(1))
'''
mod = compile_loop(TEMPLATE, {"plant_f": Kernel(plant)}, name="dynamic_helper")
value = mod.run(0.0, np.ones(1), np.zeros(1), np.zeros(0), np.zeros(1))
# a loop binding the first loop's function as it is
bound = compile_loop(OUTER, {"inner": Kernel(mod.run, compiled=True)}, name="binds_it")
print(value, bound.outer(np.ones(1)), len(mod.run.stats.cache_hits),
      len(bound.outer.stats.cache_hits))
"""

FILE_HELPER = """
from numba import njit

SCALE = 2.0


@njit
def gain(v):
    return SCALE * v
"""


@pytest.mark.parametrize("where", ["dynamic", "file"])
def test_a_loop_calling_a_helper_of_an_unimportable_module_runs_again(tmp_path, where):
    """Numba's cache imports a compiled function's module by name to load a loop: a
    loop whose helper lives in a module made at run time compiles in each process
    (a later process would fail to load it), and so does a loop that binds one of its
    functions; with the helper module a file, both load from the cache."""
    (tmp_path / "script.py").write_text(_script(DYNAMIC_HELPER_SCRIPT))
    (tmp_path / "l1c_file_helpers.py").write_text(textwrap.dedent(FILE_HELPER))
    env = _env(L1COORD_CACHE_DIR=str(tmp_path / "loops"), NUMBA_CACHE_DIR=str(tmp_path / "numba"))
    env["PYTHONPATH"] = str(tmp_path) + os.pathsep + env["PYTHONPATH"]
    runs = []
    for _ in range(2):
        value, outer, hits, outer_hits = _python(tmp_path, ["script.py", where], env).split()
        runs.append((float(value), float(outer), int(hits), int(outer_hits)))
    assert [r[:2] for r in runs] == [(2.0, 4.0), (2.0, 4.0)]
    assert runs[0][2:] == (0, 0)
    assert runs[1][2:] == ((0, 0) if where == "dynamic" else (1, 1))


# -- generated files follow the process umask ------------------------------------------------

UMASK_SCRIPT = """
import os
os.umask(0o002)
import numpy as np
from l1coord.sim.codegen import Kernel, compile_loop


def plant(t, x, u, p, dx):
    dx[0] = -x[0]


TEMPLATE = @PLANT_TEMPLATE@
mod = compile_loop(TEMPLATE, {"plant_f": Kernel(plant)}, name="umask")
print(mod.run(0.0, np.ones(1), np.zeros(1), np.zeros(0), np.zeros(1)))
"""


def test_generated_modules_and_their_cache_follow_the_umask(tmp_path):
    loops, numba_dir = tmp_path / "loops", tmp_path / "numba"
    script = tmp_path / "umask_script.py"
    script.write_text(_script(UMASK_SCRIPT))
    env = _env(L1COORD_CACHE_DIR=str(loops), NUMBA_CACHE_DIR=str(numba_dir))
    assert float(_python(tmp_path, [str(script)], env).split()[-1]) == -1.0
    files = [f for d in (loops, numba_dir) for f in d.rglob("*") if f.is_file()]
    assert any(f.suffix == ".py" for f in files) and any(f.suffix == ".nbi" for f in files)
    for f in files:
        assert stat.S_IMODE(f.stat().st_mode) == 0o664, f


def test_kernel_error_is_an_l1coord_error():
    assert issubclass(KernelError, L1CoordError)


def test_bind_names_only_declared_uses_of_a_function_kernel():
    with pytest.raises(ParameterTypeError, match="argument 'bind': expected a dict from names"):
        Kernel(scaled_plant, uses=("helper",), bind={"other": "helper_t1"})
    with pytest.raises(ParameterTypeError, match="argument 'bind': expected a dict from names"):
        Kernel(scaled_plant, uses=("helper",), bind={"helper": "not an alias"})
    with pytest.raises(ParameterTypeError, match="argument 'bind': expected None for a kernel"):
        Kernel(source="def f(x):\n    return helper(x)\n", uses=("helper",), bind={"helper": "h"})
    kern = Kernel(scaled_plant, uses=("helper",), bind={"helper": "helper_t1"})
    # the loop must bind the alias the name stands for, not the name itself
    with pytest.raises(CompilationError, match="calls the kernel 'helper_t1', which this loop"):
        compile_loop(PLANT_TEMPLATE, {"plant_f": kern, "helper": Kernel(scaled_plant)}, name="t")


def test_a_kernel_whose_file_changed_since_import_is_refused_not_mistaken(tmp_path):
    # A kernel copied into a loop is read from its file at the lines it was compiled
    # from; once lines are added above it, those lines hold another function, which
    # would be compiled under the kernel's name: the copy is refused instead.
    import importlib

    path = tmp_path / "edited_kernels.py"
    body = textwrap.dedent(
        """
        def other(t, y, ref, pc, cs, u):
            u[0] = 1.0


        def control(t, y, ref, pc, cs, u):
            m = 1
            u[0] = -2.0 * pc[0] * m
        """
    )
    path.write_text(body)
    sys.path.insert(0, str(tmp_path))
    try:
        module = importlib.import_module(path.stem)
        u = np.zeros(1)
        module.control(0.0, None, None, np.array([1.0]), None, u)
        assert u[0] == -2.0  # the function as imported
        # four lines added at the top: the lines control was compiled from now hold other's
        path.write_text("import math\n\n\n\n" + body.replace("def other", "def other_one"))
        kern = Kernel(module.control, role="user control law", constants={"m": 1})
        with pytest.raises(CompilationError, match=r"'control'.*changed since.*'other_one'"):
            compile_loop(CONTROL_TEMPLATE, {"ctrl_control": kern}, name="test_edited")
    finally:
        sys.path.remove(str(tmp_path))
        sys.modules.pop(path.stem, None)
