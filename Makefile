# Thin front end over the `sandpile` program. PROFILE = ci | quick (default) | decide | paper.
PROFILE ?= quick
CARGO ?= cargo
SANDPILE = $(CARGO) run --release --quiet --
# The experiments `make report` runs (their quick profiles are timed to fit 30 minutes each),
# and those that have a target but whose quick profiles are not timed yet.
FIGURES = fig1 fig2 fig3 fig4 fig5 fig6 fig7 fig8 fig9 modes fig10 fig11 fig12 fig13 lifetime fig14
UNTIMED =

.PHONY: all test build list report golden clean-reports bench $(FIGURES) $(UNTIMED)

build:
	$(CARGO) build --release

# The test suite (what CI runs): unit tests, physics tests, goldens of the ci profiles.
test:
	$(CARGO) test

list: build
	$(SANDPILE) list --profile $(PROFILE)

# One target per figure or table: `make fig10`, `make fig10 PROFILE=ci`. Experiments whose
# outputs another reads (fig3 and fig5 read fig4; fig7 reads fig5 and fig6; fig14 reads fig5,
# fig13 and lifetime) are run first if missing or stale.
$(FIGURES) $(UNTIMED): build
	$(SANDPILE) run $@ --profile $(PROFILE) --with-deps

# Every experiment (cached tasks are reused, so finished ones cost only their reduction), then
# reports/$(PROFILE)/index.html and index.md.
all report: build
	@for f in $(FIGURES); do $(SANDPILE) run $$f --profile $(PROFILE) --with-deps || exit 1; done
	$(SANDPILE) report --profile $(PROFILE)

# Refresh the golden snapshots (ci profiles): writes golden/*.snap.new, reviewed with
# `cargo insta review` (cargo install cargo-insta), or accepted wholesale with INSTA_UPDATE=always.
golden:
	-$(CARGO) test --test golden
	@echo "review: cargo insta review   (or accept all: INSTA_UPDATE=always cargo test --test golden)"

# Speed against error (dt and sleeping, against wall time): reports/$(PROFILE)/speed_vs_error/.
.PHONY: speed-vs-error
speed-vs-error: build
	$(SANDPILE) run $@ --profile $(PROFILE)

# The decide campaign (hours; every experiment with a [decide] profile, at nice 19, resumable,
# committing what lands): reports/decide/. `scripts/decide.sh checkpoint` before stopping.
.PHONY: decide
decide: build
	./scripts/decide.sh

# Artefact checks: each experiments/checks/<experiment>__<variant>.toml is one experiment re-run
# under a variant of its $(PROFILE) profile (half dt, sleeping off, a longer warm-up), written to
# reports/$(PROFILE)/checks/<experiment>__<variant>/; the report sets it beside the run.
CHECKS = $(basename $(notdir $(wildcard experiments/checks/*.toml)))
.PHONY: checks
checks: build
	@for c in $(CHECKS); do \
	  $(SANDPILE) run $${c%%__*} --profile $(PROFILE) --config experiments/checks/$$c.toml \
	    --out reports/$(PROFILE)/checks/$$c || exit 1; \
	done
	$(SANDPILE) report --profile $(PROFILE)

clean-reports:
	rm -rf reports/ci reports/paper

# Sleeping off against on (alpha, slope, T_a, f(w), modes): reports/$(PROFILE)/sleep_effect/.
.PHONY: sleep-effect
sleep-effect: build
	$(SANDPILE) run sleep_effect --profile $(PROFILE)

# Sleeping and freezing on the fed 3D pile (off / sleep / sleep + freeze): reports/$(PROFILE)/freeze_effect/.
.PHONY: freeze-effect
freeze-effect: build
	$(SANDPILE) run freeze_effect --profile $(PROFILE)

# Our engine against LAMMPS on the standard scenes (installs lammps if missing); last line:
# `bench: 2d_flow=<ratio> 2d_rest=<ratio> 3d_flow=<ratio>`.
bench:
	./scripts/bench.sh
