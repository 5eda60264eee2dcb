import pathlib
import re

README = pathlib.Path(__file__).resolve().parents[1] / "README.md"


def python_blocks():
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_readme_example_runs_and_succeeds(capsys):
    blocks = python_blocks()
    assert blocks, "README has no python example"
    namespace = {}
    exec(compile(blocks[0], str(README), "exec"), namespace)  # noqa: S102
    assert bool(namespace["result"].success)
    assert namespace["batch"].success.shape == (3,)
    assert namespace["sweep"].success.shape == (4,)
    assert len(namespace["combos"]) == 4


def test_readme_panda_snippet_loads(capsys):
    import os

    from chomp_jax.data import mbm_root

    try:
        root = mbm_root()
    except Exception:  # noqa: BLE001
        import pytest

        pytest.skip("MotionBenchMaker data not available")
    if not os.path.isdir(root / "panda"):
        import pytest

        pytest.skip("MotionBenchMaker data not available")
    namespace = {}
    exec(compile(python_blocks()[1], str(README), "exec"), namespace)  # noqa: S102
    assert len(namespace["problems"]) == 5
    assert namespace["robot"].dof == 7


def test_readme_config_tables_are_the_generated_schema():
    """The README ends with `chomp-jax schema`'s tables (one heading level down)."""
    from chomp_jax.app.config import schema_doc

    text = README.read_text()
    tail = text[text.index("#### Config keys"):]
    assert tail.strip() == schema_doc().replace("### ", "#### ").strip()
