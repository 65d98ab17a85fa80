# Thin front end over the `sandpile` program. PROFILE = ci | quick (default) | paper.
PROFILE ?= quick
CARGO ?= cargo
SANDPILE = $(CARGO) run --release --quiet --

.PHONY: test build list report golden fig1 fig2 fig3 fig4 fig10 clean-reports bench

build:
	$(CARGO) build --release

# The test suite (what CI runs): unit tests, physics tests, goldens of the ci profiles.
test:
	$(CARGO) test

list: build
	$(SANDPILE) list

# One target per figure or table: `make fig10`, `make fig10 PROFILE=ci`.
fig1 fig2 fig3 fig4 fig10: build
	$(SANDPILE) run $@ --profile $(PROFILE)

# Regenerate reports/$(PROFILE)/index.html and index.md from every experiment's outputs,
# running the experiments whose outputs are missing.
report: build
	$(SANDPILE) report --profile $(PROFILE) --run-missing

# Refresh the golden snapshots (ci profiles) through insta; review with `cargo insta review`.
golden:
	INSTA_UPDATE=always $(CARGO) test --test golden || true
	@echo "review the changes with: cargo insta review (or git diff golden/)"

# Our engine against LAMMPS on the standard scenes (installs lammps if missing); last line:
# `bench: 2d_flow=<ratio> 2d_rest=<ratio> 3d_flow=<ratio|pending>`.
bench:
	./scripts/bench.sh
