#!/usr/bin/env python3
"""The CLI documents itself: every option of every command shows a default or is a
flag or required, every command's help has examples, the man page generated from the
help (cmake/dmap_man.sh, Debian's help2man) names every option, and the bash
completion offers every option. Usage: check_cli_docs.py DMAP_EXE WORK_DIR"""
import os, re, subprocess, sys

dmap, work = sys.argv[1], sys.argv[2]
root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
os.makedirs(work, exist_ok=True)
failures = []
man = os.path.join(work, "dmap.1")
subprocess.run(["bash", os.path.join(root, "cmake", "dmap_man.sh"), dmap, man], check=True)
page = subprocess.run(["man", "-l", man], capture_output=True, text=True, env=dict(os.environ, MANWIDTH="200")).stdout
page = page.replace("\u2010", "-").replace("\u2212", "-")
completion = open(os.path.join(root, "cli", "dmap-completion.bash")).read()
FLAGS = {"--help", "--quiet", "--skip-existing", "--float", "--no-irregular-fallback", "--render", "--no-plots", "--json"}
for cmd in ("convert", "render", "sweep", "info"):
    help_text = subprocess.run([dmap, cmd, "--help"], capture_output=True, text=True).stdout
    if "Examples:" not in help_text or help_text.count("dmap " + cmd) < 2:
        failures.append("%s --help: fewer than two examples" % cmd)
    if "Usage: dmap " + cmd not in help_text:
        failures.append("%s --help: the usage line does not say 'dmap %s'" % (cmd, cmd))
    options = re.findall(r"^\s+(?:-\w,)?(--[a-z][a-z-]*)(.*)$", help_text, re.M)
    if len(options) < 2:
        failures.append("%s: no options parsed from --help" % cmd)
    for opt, rest in options:
        described = rest + " " + help_text.split(opt, 1)[1].split("\n--")[0][:300]
        if opt not in FLAGS and "REQUIRED" not in rest and "default" not in described and "(required" not in described \
                and "instead of" not in described and "=" not in (rest.split()[0] if rest.split() else ""):
            failures.append("%s %s: no default shown" % (cmd, opt))
        if opt not in page:
            failures.append("%s %s: not in the man page" % (cmd, opt))
        if opt not in completion:
            failures.append("%s %s: not in the bash completion" % (cmd, opt))
for f in failures:
    print("FAIL", f)
print("cli docs: %d failures" % len(failures))
sys.exit(1 if failures else 0)
