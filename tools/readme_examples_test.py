#!/usr/bin/python3
"""Runs the README's worked example as a test, so the docs cannot rot.

Takes the first ```sh block after "## Worked example" in README.md, runs each command (joined
continuation lines) in a fresh directory where `build` points at the build tree, and checks that
every command exits 0 and that every file it names after an output option exists afterwards.
Usage: readme_examples_test.py README BUILD_DIR
"""
import os, re, shlex, subprocess, sys, tempfile

OUTPUT_OPTIONS = ("--json", "--wcs", "--overlay", "--write-fits", "--out")


def main():
    readme, build = sys.argv[1], os.path.abspath(sys.argv[2])
    text = open(readme).read()
    section = text[text.index("## Worked example"):]
    block = re.search(r"```sh\n(.*?)```", section, re.S).group(1)
    commands = [c.strip() for c in block.replace("\\\n", " ").splitlines() if c.strip()]
    # Removed afterwards (its outputs are ~180 MB a run; CI and developers run it often).
    with tempfile.TemporaryDirectory(prefix="skyreg_readme_") as work:
        return run_all(commands, build, work)


def run_all(commands, build, work):
    os.symlink(build, os.path.join(work, "build"))
    failures = []
    for command in commands:
        args = shlex.split(command)
        p = subprocess.run(args, cwd=work, capture_output=True, text=True)
        print(f"$ {command}\n  exit {p.returncode}")
        if p.returncode != 0:
            failures.append(f"{command}: exit {p.returncode}: {p.stderr.strip()[:300]}")
            continue
        for i, a in enumerate(args[:-1]):
            if a in OUTPUT_OPTIONS and args[i + 1] != "-":
                if not os.path.exists(os.path.join(work, args[i + 1])):
                    failures.append(f"{command}: {args[i + 1]} was not written")
    for f in failures:
        print("FAIL " + f)
    print(f"{len(commands) - len(failures)} passed, {len(failures)} failed")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
