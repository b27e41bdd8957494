"""The Examples in the model's docstrings are true: each module's doctests run here (numpydoc
Parameters / Returns / Examples on the public API: ``flutter``, ``simulate``, ``matrix_pencil``,
``PhaseSpaceMonitor.update``, ``SweepPredictor``). The same as
``python -m pytest --doctest-modules aeroelastic_ros/model``."""

import doctest
import importlib
import pkgutil

import pytest

import aeroelastic_ros.model as model

MODULES = sorted(f"{model.__name__}.{m.name}" for m in pkgutil.iter_modules(model.__path__))
DOCUMENTED = {  # module -> the objects whose docstrings must carry examples
    "aeroelastic_ros.model.flutter": ["flutter"],
    "aeroelastic_ros.model.batch": ["simulate"],
    "aeroelastic_ros.model.identification": ["matrix_pencil"],
    "aeroelastic_ros.model.phase_space": ["PhaseSpaceMonitor.update"],
    "aeroelastic_ros.model.sweep": ["SweepPredictor"],
}


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples_hold(name):
    mod = importlib.import_module(name)
    finder = doctest.DocTestFinder()
    tests = {t.name.removeprefix(f"{name}."): t for t in finder.find(mod) if t.examples}
    for obj in DOCUMENTED.get(name, []):
        assert obj in tests, f"{name}.{obj} has no Examples"
    runner = doctest.DocTestRunner(optionflags=doctest.NORMALIZE_WHITESPACE)
    for t in tests.values():
        runner.run(t)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples in {name} failed"


def test_every_model_module_declares_all():
    for name in MODULES:
        mod = importlib.import_module(name)
        assert hasattr(mod, "__all__"), name
        missing = [n for n in mod.__all__ if not hasattr(mod, n)]
        assert not missing, (name, missing)
