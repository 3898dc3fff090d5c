"""The book's Python API page is generated from the package: a stale page fails."""

import importlib.util
import pathlib

import qimpc

ROOT = pathlib.Path(__file__).resolve().parents[2]


def _generator():
    path = ROOT / "docs" / "reference" / "python_api.py"
    spec = importlib.util.spec_from_file_location("python_api", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_python_reference_page_matches_the_package():
    gen = _generator()
    committed = gen.PAGE.read_text()
    assert committed == gen.render(qimpc), (
        "docs/reference/python.md differs from the package's docstrings: "
        "run `cargo xtask docs` and commit the page"
    )


def test_the_page_names_every_public_name():
    page = _generator().render(qimpc)
    for name in qimpc.__all__:
        if not name.startswith("__"):
            assert f"`{name}" in page, name
