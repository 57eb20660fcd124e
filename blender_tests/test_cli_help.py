"""The command line speaks for itself: every option of ``shade``,
``compare`` and ``bench`` has help text that says where its default comes
from, and every option with a fixed set of values lists them.

The parser is the add-on's own (``cli.build_parser``, in bpy), and
``--help`` is run through the ``blender`` stand-in as a user would.
"""

import argparse

import pytest

from conftest import run_blender

SUBCOMMANDS = ("shade", "compare", "bench")

#: The options of spec 8 with a fixed set of values, and those values.
CHOICES = {
    "--mode": "{flat,gouraud,phong,auto}",
    "--target": "{vertex-colors,texture,render}",
    "--specular": "{phong,blinn}",
    "--normals": "{blender,mean,area,angle}",
    "--attenuation": "{none,inverse-square}",
    "--units": "{lecture,physical}",
    "--interpolation": "{perspective,affine}",
}


def subparsers(extension) -> dict:
    parser = extension.addon.cli.build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return action.choices


def options(parser):
    return [a for a in parser._actions if a.option_strings and not isinstance(a, argparse._HelpAction)]


def test_the_three_subcommands_are_there(extension):
    assert set(SUBCOMMANDS) <= set(subparsers(extension))


@pytest.mark.parametrize("name", SUBCOMMANDS)
def test_every_option_has_help_that_says_where_its_default_comes_from(extension, name):
    parser = subparsers(extension)[name]
    assert len(options(parser)) >= 4
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        flag = "/".join(action.option_strings) or action.dest
        assert action.help and len(action.help) > 10, f"{name} {flag}: no help"
        if action.option_strings:
            assert "default:" in action.help or "(required)" in action.help, f"{name} {flag}: no default named"


@pytest.mark.parametrize("name", ("shade", "compare"))
def test_options_with_fixed_values_list_them(extension, name):
    parser = subparsers(extension)[name]
    shown = {a.option_strings[0]: a.metavar for a in options(parser)}
    for flag, choices in CHOICES.items():
        if flag in shown:
            assert shown[flag] == choices, (name, flag, shown[flag])
    if name == "shade":
        assert set(CHOICES) <= set(shown)
    else:
        assert "{eevee,cycles}" in shown["--engines"] and "{flat,gouraud,phong}" in shown["--modes"]


def test_scene_defaults_are_named_with_a_new_scenes_value(extension):
    parser = subparsers(extension)["shade"]
    helps = {a.option_strings[0]: a.help for a in options(parser)}
    assert "the scene's Shading Lab setting (gouraud in a new scene)" in helps["--mode"]
    assert "(1024 in a new scene)" in helps["--resolution"]
    assert "(ShadingLab in a new scene)" in helps["--attribute"]


def test_help_on_the_command_line_lists_the_choices(extension):
    proc = run_blender("--command", "shading_lab", "shade", "--help")
    assert proc.returncode == 0, proc.stderr
    for choices in CHOICES.values():
        assert choices in proc.stdout
    assert "Shading Lab setting" in proc.stdout
