#!/usr/bin/env python3
"""Runs a benchmark and writes its Markdown output into docs/performance.md.

Usage: write_doc.py NAME [--doc FILE] -- COMMAND [ARGS...]

COMMAND's standard output is shown as it comes and, if COMMAND exits 0,
replaces what stands between the lines "<!-- bench:NAME -->" and
"<!-- /bench:NAME -->" of the doc (default docs/performance.md). On failure
the doc is left as it was and COMMAND's exit status is returned.
"""
import subprocess
import sys


def main(argv):
    if "--" not in argv or argv.index("--") < 1 or argv.index("--") == len(argv) - 1:
        sys.exit(__doc__)
    split = argv.index("--")
    options, command = argv[:split], argv[split + 1:]
    name, doc = options[0], "docs/performance.md"
    if len(options) == 3 and options[1] == "--doc":
        doc = options[2]
    elif len(options) != 1:
        sys.exit(__doc__)
    begin, end = f"<!-- bench:{name} -->", f"<!-- /bench:{name} -->"

    def read_doc():
        lines = open(doc, encoding="utf-8").read().split("\n")
        if lines.count(begin) != 1 or lines.count(end) != 1 or lines.index(begin) > lines.index(end):
            sys.exit(f"write_doc.py: {doc} needs exactly one '{begin}' line before one '{end}' line")
        return lines

    read_doc()  # fail before a long run, not after it

    output = []
    with subprocess.Popen(command, stdout=subprocess.PIPE, text=True) as bench:
        for line in bench.stdout:
            sys.stdout.write(line)
            sys.stdout.flush()
            output.append(line)
    if bench.returncode != 0:
        print(f"write_doc.py: {command[0]} exited {bench.returncode}; {doc} not changed",
              file=sys.stderr)
        return bench.returncode
    body = "".join(output).strip("\n").split("\n")
    lines = read_doc()  # as it is now: it may have been edited during the run
    lines = lines[: lines.index(begin) + 1] + body + lines[lines.index(end):]
    with open(doc, "w", encoding="utf-8") as f:
        f.write("\n".join(lines))
    print(f"write_doc.py: wrote {len(body)} lines into {doc} ({name})", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
