"""The `blender` stand-in on the bpy module (spec 8). Started by ./blender.

It does what the Blender program does with these arguments, in order:

- loads the user preferences (``BLENDER_USER_RESOURCES``), which enables the
  installed extensions, unless ``--factory-startup`` is given;
- ``--command NAME ARGS...``: runs the command that an extension registered
  with ``bpy.utils.register_cli_command`` and exits with its return value;
- otherwise, ``-b``/``--background`` (accepted, always on), a ``.blend``
  file to open, ``--python SCRIPT`` / ``--python-expr EXPR`` run in order,
  ``--python-exit-code N`` (exit status on a Python error; Blender's default
  is 0), and ``--`` to end Blender's arguments (the script reads
  ``sys.argv`` after ``--`` as in Blender).

To find the command the extension registered, the stand-in records every
``register_cli_command`` call (passing each through to Blender) while the
preferences load.
"""

import os
import runpy
import sys
import traceback


def main(argv):
    import bpy

    commands = {}
    real_register = bpy.utils.register_cli_command

    def recording_register(name, fn):
        commands[name] = fn
        return real_register(name, fn)

    bpy.utils.register_cli_command = recording_register
    try:
        if "--factory-startup" not in argv:
            bpy.ops.wm.read_userpref()
    finally:
        bpy.utils.register_cli_command = real_register

    if "--command" in argv:
        i = argv.index("--command")
        if i + 1 >= len(argv):
            print("Error: --command requires a name", file=sys.stderr)
            return 1
        name, rest = argv[i + 1], argv[i + 2:]
        if name not in commands:
            print(f"Error: command \"{name}\" not found (installed commands: "
                  f"{', '.join(sorted(commands)) or 'none'}; is the extension installed and enabled in "
                  f"{os.environ.get('BLENDER_USER_RESOURCES', 'the user folder')}?)", file=sys.stderr)
            return 1
        sys.argv = ["blender", "--command", name, *rest]
        code = commands[name](rest)
        return int(code or 0)

    exit_code_on_error = 0
    blender_args = argv[: argv.index("--")] if "--" in argv else argv
    sys.argv = ["blender", *argv]
    i = 0
    while i < len(blender_args):
        arg = blender_args[i]
        try:
            if arg in ("-b", "--background", "--factory-startup", "-noaudio", "--quiet", "-q"):
                pass
            elif arg == "--python-exit-code":
                i += 1
                exit_code_on_error = int(blender_args[i])
            elif arg in ("--python", "-P"):
                i += 1
                runpy.run_path(blender_args[i], run_name="__main__")
            elif arg == "--python-expr":
                i += 1
                exec(compile(blender_args[i], "<string>", "exec"), {"__name__": "__main__"})
            elif arg.endswith(".blend"):
                bpy.ops.wm.open_mainfile(filepath=os.path.abspath(arg))
            else:
                print(f"Error: unknown argument for the stand-in: {arg}", file=sys.stderr)
                return 1
        except SystemExit as exc:
            return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        except Exception:
            traceback.print_exc()
            if exit_code_on_error:
                return exit_code_on_error
        i += 1
    return 0


if __name__ == "__main__":
    code = main(sys.argv[1:])
    sys.stdout.flush()
    sys.stderr.flush()
    # bpy's atexit teardown can be slow or noisy; the exit status is what counts.
    os._exit(code)
