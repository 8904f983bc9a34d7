# The two commands a newcomer needs:  make demo  and  make test.
# Both set up what they need first (system packages when root, .venv, the database).

.PHONY: demo test bootstrap lint typecheck pytest clean-db openapi fuzz

demo:
	@scripts/bootstrap.sh demo
	.venv/bin/frictionmap demo

test:
	@scripts/bootstrap.sh test
	.venv/bin/ruff check .
	.venv/bin/ruff format --check .
	.venv/bin/mypy
	.venv/bin/pytest

bootstrap:
	@scripts/bootstrap.sh test

lint:
	.venv/bin/ruff check . && .venv/bin/ruff format --check .

typecheck:
	.venv/bin/mypy

pytest:
	.venv/bin/pytest

openapi:
	.venv/bin/frictionmap openapi > docs/openapi.json

# A longer schemathesis run than CI's (tests/server/test_fuzz.py), with a random seed.
FUZZ_EXAMPLES ?= 500
fuzz:
	@scripts/bootstrap.sh test
	FRICTIONMAP_FUZZ_EXAMPLES=$(FUZZ_EXAMPLES) .venv/bin/pytest tests/server/test_fuzz.py -p no:cacheprovider

clean-db:
	-.venv/bin/frictionmap db stop
	rm -rf .data/postgres
