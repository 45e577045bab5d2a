"""The product links no evaluation code (issue 23 section 4).

Usage: product_links_no_eval_test.py SKYREG_EVAL SKYREG [PYTHON_MODULE]

nm -C lists the symbols of each binary; the skyreg program and the Python module (when built)
must define none in the namespaces of eval/ (skyreg::bench, skyreg::experiment, skyreg::testing), and
skyreg-eval must define some (so the check can see them when they are there).
"""
import re
import subprocess
import sys

EVAL_NAMESPACE = re.compile(r"\bskyreg::(bench|experiment|testing)::")


def eval_symbols(path):
    out = subprocess.run(["nm", "-C", "--defined-only", path], capture_output=True, text=True,
                         check=True).stdout
    return [line for line in out.splitlines() if EVAL_NAMESPACE.search(line)]


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    skyreg_eval, products = sys.argv[1], sys.argv[2:]
    failed = False
    for product in products:
        found = eval_symbols(product)
        print("%s: %d evaluation symbols" % (product, len(found)))
        for line in found[:10]:
            print("  " + line)
        failed |= bool(found)
    control = eval_symbols(skyreg_eval)
    print("%s: %d evaluation symbols (the control: must be > 0)" % (skyreg_eval, len(control)))
    failed |= not control
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
