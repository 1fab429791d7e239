"""Lean installs: a plugin whose optional dependency group is missing is listed as needing it."""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from musician import PluginError, extras, registry as registry_module
from musician.cli import main
from musician.registry import PluginRegistry

from conftest import toy_source

MISSING = "musician_absent_engine_xyz"


@pytest.fixture
def absent_is_rl(monkeypatch):
    monkeypatch.setitem(extras.MODULE_EXTRAS, MISSING, "rl")


def requiring(source: str, line: str) -> str:
    return source.replace("    registrar.check_overrides", f"    {line}\n    registrar.check_overrides")


def test_missing_extra_is_named_not_broken(fake_plugins, absent_is_rl, monkeypatch):
    eps = fake_plugins("toy-extras", {"imports_it": "toy_imports", "declares_it": "toy_declares",
                                      "unknown_module": "toy_unknown"},
                       {"toy_imports": f"import {MISSING}\n",
                        "toy_declares": requiring(toy_source(), f"registrar.requires({MISSING!r})"),
                        "toy_unknown": "import musician_not_an_extra_xyz\n"})
    registry = PluginRegistry(eps)
    infos = {i.name: i for i in registry.load_all()}
    for name in ("imports_it", "declares_it"):
        assert infos[name].status == "needs"
        assert infos[name].reason == "needs `pip install musician[rl]`"
    assert infos["unknown_module"].status == "broken"  # not an optional module of musician
    with pytest.raises(PluginError, match=r"plugin 'declares_it' needs `pip install musician\[rl\]`"):
        registry.get("declares_it")

    monkeypatch.setattr(registry_module.md, "entry_points", lambda group: eps)
    out = CliRunner().invoke(main, ["plugins"]).output
    line = next(row for row in out.splitlines() if "declares_it" in row)
    assert "needs `pip install musician[rl]`" in line and "broken" not in line


def test_a_backend_s_engine_module_is_required(fake_plugins, absent_is_rl):
    source = toy_source().replace('name = "toy_slide"', f'name = "toy_slide"\n    requires = ({MISSING!r},)')
    registry = PluginRegistry(fake_plugins("toy-engine", {"bell": "toy_engine_bell"},
                                           {"toy_engine_bell": source}))
    [info] = registry.load_all()
    assert (info.status, info.reason) == ("needs", "needs `pip install musician[rl]`")


def test_needs_message_groups_extras():
    assert extras.needs_message(["torch.nn", "mujoco", "stable_baselines3"]) == \
        "needs `pip install musician[mujoco,rl]`"
    assert extras.needs_message(["foo"]) == "needs `pip install foo`"
    assert extras.missing_modules(["numpy", "numpy.linalg", MISSING]) == [MISSING]


def test_built_in_plugins_declare_their_libraries():
    infos = {i.name: i for i in PluginRegistry().load_all()}
    assert "torch" in infos["xylophone_psyonic"].requires
    assert "torch" in infos["piano_hand"].requires
    assert all(infos[n].status == "ok" for n in ("piano_hand", "guzheng_pr2", "xylophone_psyonic"))
