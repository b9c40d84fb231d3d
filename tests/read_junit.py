"""Reads a JUnit XML file with junitparser (PyPI, independent of the bench) and prints what it
found as JSON: the document's counts and time, and per suite its name, counts, time and cases
(class name, name, time, and each result's tag, type, message and text). tests/it/junit.rs,
tests/it/partition.rs and tests/it/study.rs compare it with the bench's own reports."""

import json
import sys

from junitparser import Error, Failure, JUnitXml, Skipped


def result_of(r):
    tag = "failure" if isinstance(r, Failure) else "error" if isinstance(r, Error) else "skipped" if isinstance(r, Skipped) else type(r).__name__
    return {"tag": tag, "type": r.type, "message": r.message, "text": r.text}


def main(path):
    xml = JUnitXml.fromfile(path)
    suites = []
    for suite in xml:
        cases = []
        for case in suite:
            cases.append(
                {
                    "classname": case.classname,
                    "name": case.name,
                    "time": case.time,
                    "results": [result_of(r) for r in case.result],
                    "system_out": case.system_out,
                }
            )
        suites.append(
            {
                "name": suite.name,
                "tests": suite.tests,
                "failures": suite.failures,
                "errors": suite.errors,
                "time": suite.time,
                "cases": cases,
            }
        )
    doc = {
        "name": xml.name,
        "tests": xml.tests,
        "failures": xml.failures,
        "errors": xml.errors,
        "time": xml.time,
        "suites": suites,
    }
    print(json.dumps(doc))


if __name__ == "__main__":
    main(sys.argv[1])
