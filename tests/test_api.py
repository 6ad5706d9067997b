import importlib

import pytest

PACKAGES = [
    "hylos",
    "hylos.geometry",
    "hylos.terrain",
    "hylos.kinetostatics",
    "hylos.criteria",
    "hylos.posture",
    "hylos.control",
    "hylos.sim",
    "hylos.model",
    "hylos.report",
]


@pytest.mark.parametrize("name", PACKAGES)
def test_every_name_in_all_resolves(name):
    mod = importlib.import_module(name)
    assert mod.__all__, f"{name} exports nothing"
    missing = [n for n in mod.__all__ if not hasattr(mod, n)]
    assert not missing, f"{name}.__all__ names missing attributes: {missing}"
    assert len(set(mod.__all__)) == len(mod.__all__)


def test_version_matches_package_metadata():
    from importlib.metadata import version

    import hylos

    assert hylos.__version__ == version("hylos")
