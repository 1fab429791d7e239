"""The mistakes a third-party plugin author makes in packaging and registering a plugin (the s29
audit of the author's journey, findings 3-8, 13 and 14): each is told in one line naming the
cause, with a hint that is true, from every command; ``--debug`` shows the original traceback.

Each broken plugin is a throw-away distribution on ``sys.path`` (``fake_plugins``); the CLI runs
in-process. Nothing here imports an engine or runs a simulation.
"""

from __future__ import annotations

import traceback

import pytest
from click.testing import CliRunner

from conftest import one_error_line, toy_source
from musician.cli import main
from musician.config import build_config
from musician.errors import PluginError
from musician.registry import PluginRegistry

HEAD = "import musician\n\n\n@musician.hookimpl\ndef register_components(registrar):\n"
"""A plugin module up to its hook's body (the hook's ``def`` is on line 5)."""
TRIALS = "trials: Annotated[int, Range(ge=1, le=64)] = 6"
SPEED = "strike_speed_m_s: Annotated[float, Range(gt=0, le=10)] = 1.0"


def invoke(*args: str):
    return CliRunner().invoke(main, list(args))


def keys_error(plugin: str, *needles: str) -> str:
    """The one line ``musician run --plugin PLUGIN --keys`` prints for a broken plugin."""
    return one_error_line(invoke("run", "--plugin", plugin, "--keys"), "PluginError",
                          f"plugin {plugin!r} is broken: ", *needles)


def plugins_row(name: str) -> list[str]:
    """The cells of ``name``'s row in ``musician plugins`` (a wrapped cell's lines joined)."""
    result = invoke("plugins")
    assert result.exit_code == 0, result.output
    rows = [[c.strip() for c in line.strip("│").split("│")] for line in result.stdout.splitlines()
            if line.startswith("│")]
    start = next(i for i, row in enumerate(rows) if row[0] == name)
    cells = rows[start]
    for more in rows[start + 1:]:
        if more[0]:
            break
        cells = [f"{a} {b}".strip() for a, b in zip(cells, more)]
    return cells


# ---- finding 3: a hook that registers nothing ---------------------------------------------


def test_a_hook_that_registers_nothing_is_broken_and_fails_the_kit(fake_plugins):
    fake_plugins("dist-idle", {"idle": "t3_idle", "silent": "t3_silent"},
                 {"t3_idle": HEAD + "    return {'instrument': object}\n",
                  "t3_silent": HEAD + "    pass\n"})
    keys_error("idle", "register_components registered nothing (it returned a dict, which is "
                       "ignored)", "(hint: call the registrar's methods in it (registrar.config(")
    keys_error("silent", "is broken: register_components registered nothing (hint: ")
    assert plugins_row("idle")[-1].startswith("broken: register_components registered nothing")
    check = invoke("check", "--plugin", "idle")
    assert check.exit_code == 1, check.output
    assert check.stdout.startswith("FAILED  plugin_loads: plugin 'idle' does not load: "
                                   "register_components registered nothing")


def test_a_plugin_with_nothing_for_the_kit_to_check_fails_the_kit(fake_plugins):
    fake_plugins("dist-thin", {"thin": "t3_thin"},
                 {"t3_thin": HEAD + "    registrar.check_overrides({'trials': 2})\n"})
    check = invoke("check", "--plugin", "thin")
    assert check.exit_code == 1, check.output
    assert check.stdout.splitlines()[1].startswith(
        "FAILED  components_registered: the plugin registers no component, config or backend")


# ---- finding 4: a default outside its range -----------------------------------------------


def test_a_default_outside_its_range_is_blamed_on_the_default(fake_plugins):
    source = toy_source().replace(TRIALS, TRIALS.replace("= 6", "= 200"))
    fake_plugins("dist-wide", {"wide": "t4_wide"}, {"t4_wide": source})
    line = keys_error("wide", "the default of BellConfig.trials (200) is outside its range [1, 64]",
                      "(hint: give BellConfig.trials a default in its range, or widen the Range)")
    assert "check_overrides" not in line


# ---- finding 5: a default of the wrong type -----------------------------------------------


@pytest.mark.parametrize("i, old, new, said", [
    (0, TRIALS, TRIALS.replace("= 6", '= "8"'), "BellConfig.trials is a str ('8'), expected int"),
    (1, SPEED, SPEED.replace("= 1.0", '= "0.4"'),
     "BellConfig.strike_speed_m_s is a str ('0.4'), expected float"),
    (2, TRIALS, TRIALS.replace("= 6", "= True"), "BellConfig.trials is a bool (True), expected int"),
])
def test_a_default_of_the_wrong_type_is_refused_at_load_naming_field_value_and_type(
        fake_plugins, i, old, new, said):
    fake_plugins(f"dist-typed{i}", {f"typed{i}": f"t5_typed{i}"},
                 {f"t5_typed{i}": toy_source().replace(old, new)})
    keys_error(f"typed{i}", f"the default of {said}", "(hint: give the field a default of its "
                                                     "annotated type")


def test_an_int_default_for_a_float_field_loads_and_set_still_parses_strings(fake_plugins):
    assert SPEED in toy_source()  # else the replacement below would change nothing
    source = toy_source().replace(SPEED, SPEED.replace("= 1.0", "= 1"))
    info = PluginRegistry(fake_plugins("dist-int", {"whole": "t5_whole"},
                                       {"t5_whole": source})).get("whole")
    assert build_config(info.config_class, {"trials": "3", "strike_speed_m_s": "0.5"}).trials == 3


# ---- finding 6: an exception while the plugin's module is imported ------------------------


@pytest.mark.parametrize("i, source, needles, hint", [
    (0, "import musician\n\nRATIO = 1 / 0\n", ("ZeroDivisionError: division by zero [raised at ",
                                               "t6_import0.py:3 in <module>]"), "fix the plugin's code"),
    (1, "import sys\nsys.exit(3)\n", ("SystemExit: 3 [raised at ", "t6_import1.py:2 in <module>]"),
     "fix the plugin's code"),
    (2, "from dataclasses import dataclass\n\n\n@dataclass\nclass C:\n    xs: list = []\n",
     ("ValueError: mutable default", "t6_import2.py:"), "fix the plugin's code"),
    (3, "import t6_import3.helpers\n", ("No module named 't6_import3.helpers'",
                                        "t6_import3.py:1 in <module>]"), "fix the plugin's code"),
    (4, "import a_dependency_nobody_installed\n",
     ("No module named 'a_dependency_nobody_installed' [raised at ", "t6_import4.py:1 in <module>]"),
     "reinstall it (a dependency may be missing)"),
])
def test_an_import_error_names_the_plugins_line_and_a_true_hint(fake_plugins, i, source, needles, hint):
    fake_plugins(f"dist-import{i}", {f"imp{i}": f"t6_import{i}"}, {f"t6_import{i}": source})
    line = keys_error(f"imp{i}", *needles, f"(hint: {hint}")
    if hint.startswith("fix"):
        assert "(`musician --debug ...` shows the traceback)" in line and "reinstall" not in line


def test_debug_shows_the_traceback_of_the_plugins_own_import_error(fake_plugins):
    fake_plugins("dist-zero", {"zero": "t6_zero"}, {"t6_zero": "import musician\n\nRATIO = 1 / 0\n"})
    for command in (("run", "--plugin", "zero", "--keys"), ("check", "--plugin", "zero")):
        result = invoke("--debug", *command)
        assert isinstance(result.exception, PluginError), (command, result.output)
        shown = "".join(traceback.format_exception(result.exception))
        assert 't6_zero.py", line 3, in <module>' in shown and "RATIO = 1 / 0" in shown, shown
        assert "ZeroDivisionError: division by zero" in shown


# ---- finding 7: a wrong entry point, an undecorated hook ----------------------------------


def test_an_entry_point_naming_no_module_says_to_check_the_pyproject(fake_plugins):
    fake_plugins("dist-ep", {"typo": "t7_real.plugn", "gone": "t7_gone"}, {"t7_real": HEAD + "    pass\n"})
    for name, value in (("typo", "t7_real.plugn"), ("gone", "t7_gone")):
        line = keys_error(name, f"the entry point {name} = {value!r} of distribution 'dist-ep' "
                                "names a module that does not exist",
                          "(hint: check [project.entry-points.musician] in its pyproject.toml")
        assert "dependency" not in line


def test_a_module_function_entry_point_says_to_name_the_module(fake_plugins):
    fake_plugins("dist-func", {"func": "t7_func:register_components"}, {"t7_func": HEAD + "    pass\n"})
    keys_error("func", "names 'register_components', not a module; its value must name the module "
                       "that holds the @musician.hookimpl register_components",
               '(hint: write func = "t7_func" under [project.entry-points.musician]')


def test_a_hook_without_hookimpl_says_to_decorate_it(fake_plugins):
    fake_plugins("dist-bare", {"bare": "t7_bare"},
                 {"t7_bare": "def register_components(registrar):\n    pass\n"})
    keys_error("bare", "its register_components (t7_bare.py:1) is not marked as a hook",
               "(hint: decorate it with @musician.hookimpl)")


# ---- finding 8: no plugin of that name ----------------------------------------------------


UNKNOWN_COMMANDS = {
    "run": ("run", "--plugin", "bell", "--quiet"),
    "run --keys": ("run", "--plugin", "bell", "--keys"),
    "check": ("check", "--plugin", "bell"),
    "render": ("render", "--plugin", "bell", "--score", "score.mid", "-o", "out.wav"),
    "verify": ("verify", "--plugin", "bell", "--quiet"),
}


@pytest.fixture
def misnamed(fake_plugins, tmp_path, monkeypatch):
    """A plugin named ``bel`` installed, and a distribution requiring musician whose entry points
    are in the misspelt group ``musicians``: what ``--plugin bell`` finds."""
    fake_plugins("dist-bel", {"bel": "t8_bel"}, {"t8_bel": HEAD + "    pass\n"})
    site = tmp_path / "site_group"
    info = site / "musician_chime-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: musician-chime\nVersion: 0.1\n"
                                   "Requires-Dist: musician[mujoco]>=0.1\n")
    (info / "entry_points.txt").write_text("[musicians]\nbell = musician_chime.plugin\n")
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.chdir(tmp_path)


@pytest.mark.parametrize("command", [
    *UNKNOWN_COMMANDS, "sweep",
])
def test_an_unknown_plugin_is_one_error_from_every_command(misnamed, command):
    args = UNKNOWN_COMMANDS.get(command, ("sweep", "--plugin", "bell", "--quiet"))
    line = one_error_line(invoke(*args), "PluginError", "no plugin named 'bell'; installed plugins: ",
                          "; did you mean 'bel'?",
                          "distribution 'musician-chime' requires musician but declares no entry "
                          "point in the group 'musician' (it declares 'musicians')",
                          "(hint: plugins are found through the entry-point group `musician` of "
                          "installed distributions")
    assert line == one_error_line(invoke(*UNKNOWN_COMMANDS["run"]), "PluginError")


# ---- finding 13: a plugin named like a built-in -------------------------------------------


def test_a_plugin_named_like_a_built_in_is_named_as_the_cause(fake_plugins):
    fake_plugins("musician-bell", {"backends": "t13_clash"}, {"t13_clash": HEAD + "    pass\n"})
    hint = "(hint: uninstall one of them or rename the entry point in musician-bell)"
    line = keys_error("piano_hand", "backend 'mujoco' comes from plugin 'backends', which is broken: "
                                    "plugin name 'backends' is registered twice", hint)
    assert "known backends" not in line
    check = invoke("check", "--plugin", "backends")
    assert check.exit_code == 1 and hint in check.stdout, check.output


# ---- finding 14: a broken plugin's row ----------------------------------------------------


def test_a_broken_plugins_row_lists_nothing_as_registered(fake_plugins):
    source = toy_source().replace('    registrar.uses_backend("toy_slide")\n',
                                  '    registrar.uses_backend("toy_slide")\n'
                                  '    raise RuntimeError("oops in my hook")\n')
    fake_plugins("dist-oops", {"oops": "t14_oops"}, {"t14_oops": source})
    name, _, _, components, learners, backend, status = plugins_row("oops")
    assert (components, learners, backend) == ("-", "-", "-")
    assert status.startswith("broken: RuntimeError: oops in my hook")
    keys_error("oops", "RuntimeError: oops in my hook [raised at ", "t14_oops.py:",
               "in register_components]")
