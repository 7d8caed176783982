"""Checks the workbench's OpenAPI document with openapi-spec-validator and validates real
exchanges against it (used by tests/openapi.rs).

    python3 tests/openapi_check.py DOC.json EXCHANGES.json

DOC.json is the document as `GET /api/openapi.json` answered it. EXCHANGES.json is a list of
`{"kind": "request"|"invalid_request"|"response", "method", "path" (the document's template), "status",
"content_type", "body"}`: each body is validated against the schema the document declares for
that operation (its request body, or its response of that status; an `invalid_request` must
be refused by it), and every example of the
document against the schema it illustrates. Prints one line per failure and exits 1 if any.
"""

import json
import sys

from openapi_schema_validator import OAS31Validator
from openapi_spec_validator import validate
from referencing import Registry, Resource
from referencing.jsonschema import DRAFT202012

BASE = "urn:wismo:openapi"


def pointer(*parts):
    escaped = (str(p).replace("~", "~0").replace("/", "~1") for p in parts)
    return BASE + "#/" + "/".join(escaped)


def main():
    with open(sys.argv[1], encoding="utf-8") as f:
        doc = json.load(f)
    with open(sys.argv[2], encoding="utf-8") as f:
        exchanges = json.load(f)

    # Raises with the first violation of the OpenAPI 3.1 schema and its rules.
    validate(doc)

    registry = Registry().with_resource(
        BASE, Resource.from_contents(doc, default_specification=DRAFT202012)
    )
    failures = []

    def check(what, ptr, instance):
        validator = OAS31Validator({"$ref": ptr}, registry=registry)
        for error in validator.iter_errors(instance):
            at = "/".join(str(p) for p in error.absolute_path)
            failures.append(f"{what}: at `{at}`: {error.message[:400]}")

    checked = 0
    for e in exchanges:
        method, path, ct = e["method"].lower(), e["path"], e["content_type"]
        op = doc["paths"].get(path, {}).get(method)
        if op is None:
            failures.append(f"{method} {path}: not in the document")
            continue
        if e["kind"] in ("request", "invalid_request"):
            content = (op.get("requestBody") or {}).get("content", {})
            where = ("paths", path, method, "requestBody", "content", ct, "schema")
            what = f"{method} {path} request ({ct})"
        else:
            status = str(e["status"])
            response = op["responses"].get(status)
            if response is None:
                failures.append(f"{method} {path}: status {status} is not documented")
                continue
            content = response.get("content", {})
            where = ("paths", path, method, "responses", status, "content", ct, "schema")
            what = f"{method} {path} {status} ({ct})"
        if ct not in content:
            failures.append(f"{what}: content type not documented ({sorted(content)})")
            continue
        if e["kind"] == "invalid_request":
            validator = OAS31Validator({"$ref": pointer(*where)}, registry=registry)
            if validator.is_valid(e["body"]):
                failures.append(f"{what}: the schema accepts a body the server refuses")
        else:
            check(what, pointer(*where), e["body"])
        checked += 1

    # Every example of the document against its own schema.
    examples = 0
    for path, item in doc["paths"].items():
        for method, op in item.items():
            if not isinstance(op, dict) or "responses" not in op:
                continue
            bodies = [("requestBody", (op.get("requestBody") or {}).get("content", {}))]
            bodies += [
                (f"responses/{s}", r.get("content", {})) for s, r in op["responses"].items()
            ]
            for where, content in bodies:
                for ct, media in content.items():
                    base = ["paths", path, method, *where.split("/"), "content", ct, "schema"]
                    values = []
                    if "example" in media:
                        values.append(("example", media["example"]))
                    for name, ex in (media.get("examples") or {}).items():
                        values.append((f"example {name}", ex["value"]))
                    for name, value in values:
                        check(f"{method} {path} {where} {ct} {name}", pointer(*base), value)
                        examples += 1

    for f in failures:
        print(f"openapi_check: {f}")
    print(f"openapi_check: document valid; {checked} exchanges and {examples} examples checked")
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
