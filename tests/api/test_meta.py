"""Meta-tests over the whole package: explicit __all__, no silent keyword arguments."""

import importlib
import inspect
import pkgutil

import pytest

import l1coord

MODULES = sorted(
    m.name
    for m in pkgutil.walk_packages(l1coord.__path__, "l1coord.")
    if not m.name.split(".")[-1].startswith("_")
)


@pytest.mark.parametrize("name", MODULES)
def test_module_declares_all(name):
    mod = importlib.import_module(name)
    assert isinstance(getattr(mod, "__all__", None), (list, tuple)), name
    for item in mod.__all__:
        assert hasattr(mod, item), f"{name}.__all__ lists missing {item!r}"


@pytest.mark.parametrize("name", MODULES)
def test_no_var_keyword_arguments_in_public_api(name):
    mod = importlib.import_module(name)
    for item in getattr(mod, "__all__", ()):
        obj = getattr(mod, item)
        targets = [obj]
        if inspect.isclass(obj):
            targets = [
                getattr(obj, m)
                for m in dir(obj)
                if not m.startswith("_") and callable(getattr(obj, m, None))
            ]
            targets.append(obj.__init__)
        for fn in targets:
            if not (getattr(fn, "__module__", "") or "").startswith("l1coord"):
                continue  # inherited from Python or a dependency
            try:
                sig = inspect.signature(fn)
            except (TypeError, ValueError):
                continue
            bad = [p for p in sig.parameters.values() if p.kind is p.VAR_KEYWORD]
            allowed = getattr(fn, "__name__", "") in ("replace", "make")  # typed overrides
            assert not bad or allowed, f"{name}.{item}: {fn} takes **{bad[0].name}"


def test_unknown_keyword_is_an_error():
    from l1coord.l1 import L1OutputFeedback

    with pytest.raises(TypeError):
        L1OutputFeedback(A_m=[[-1.0]], B_m=[[1.0]], W=[[-1.0]], k=1.0, T_s=0.1, gamma=3)
