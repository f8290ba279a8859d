# exocal — the paper study as Make targets over stage files: an edit reruns only what
# depends on it. `make reproduce` runs every stage and prints a timing line per stage.
#
#   make reproduce   simulate → ingest → sync → search → average → validate → sensitivity → twin-check → report,
#                    and the paper-exact configuration: pe-search → pe-average → pe-validate → pe-gap → pe-report
#   make reproduce DATASET=dir DEVICE=file PIPELINE=file OUT=dir
#                    a lab's dataset: ingest → sync → search → average → validate → sensitivity → report
#                    into OUT/build and OUT/reports (OUT default: out/<dataset folder's name>)
#   make example-lab datasets/example-lab/ regenerated from the twin (tests/suite/example_lab.rs checks it)
#   make cohorts     the study on N twin cohorts (seeds) → reports/cohorts.json (minutes)
#   make error-budget  each twin error source off / alone → reports/error_budget.json (minutes)
#   make adaptive-no-slippage  the adaptive filter with slippage off → reports/adaptive_no_slippage.json
#   make test        the test suite (what CI runs); make test-reproducible: reports/ from two folders
#   make bench       criterion benches
#   make bench-exo-csv  the exo CSV reader on 1 M rows: its number parser beside the hand-written one
#   make bench-xdf   a 30-minute XDF session: exocal's reader beside pyxdf's load_xdf, and the ratio
#   make lab-formats-xdf  the study from the twin's XDF sessions against its native files (minutes)
#   make solver-sweep  the study under ten solver configurations → reports/solver_sweep.{json,md} (~1.5 h)
#   make lab-formats  the study on the twin written as QTM TSV, OpenSim TRC and Nexus CSV against the
#                    native run: links and MAEs compared → $(BUILD)/lab-formats/lab_formats.json
#   make lab-formats-counts  the study on the twin recorded as raw 12-bit counts vs in degrees (~2 min)
#   make slurm       the study as SLURM jobs (pipelines/slurm/cluster.conf); make test-slurm

SHELL    := /bin/bash
CARGO    ?= cargo
EXOCAL   := target/release/exocal
DEVICE   ?= pipelines/devices/maestro-twin.toml
PIPELINE ?= pipelines/paper.toml
# A lab's dataset (DATASET=dir) goes into its own output folder; the twin into build/, reports/.
ifdef DATASET
OUT      ?= out/$(notdir $(patsubst %/,%,$(DATASET)))
endif
ifdef OUT
REPORTS  := $(OUT)/reports
BUILD    := $(OUT)/build
endif
REPORTS  ?= reports
BUILD    ?= build
TIMINGS  := $(BUILD)/timings
COMMA    := ,

# Run a stage and record its wall time: $(call timed,NAME,COMMAND)
define timed
	@mkdir -p $(TIMINGS)
	@start=$$(date +%s%N); $(2) || exit $$?; end=$$(date +%s%N); ms=$$(( (end - start) / 1000000 )); \
	  printf '%-12s %5d.%03d s\n' "$(1)" $$((ms / 1000)) $$((ms % 1000)) > $(TIMINGS)/$(1).txt
endef

SOURCES := $(shell find src crates -name '*.rs') Cargo.toml Cargo.lock $(wildcard crates/*/Cargo.toml) $(wildcard crates/view/assets/*.* crates/view/assets/three/*.js)

.PHONY: lab-formats lab-formats-counts lab-formats-xdf bench-xdf bench-exo-csv reproduce example-lab test-reproducible test bench solver-sweep bench-python timings clean-build twin-check slurm test-slurm cohorts error-budget adaptive-no-slippage adaptive-links extended test-latex test-report lint test-view

# Built by `cargo test --no-run`, not `cargo build`: one feature resolution (dev-dependencies
# included) for the binary and the tests, so `make reproduce` and `make test` share one build
# of every dependency instead of compiling polars twice.
$(EXOCAL): $(SOURCES)
	$(CARGO) test --release --locked --no-run
	@touch $@

COHORT   := datasets/maestro-twin/cohort.toml
PUBLISHED := pipelines/paper-published.toml

ifdef DATASET
# A lab's recordings: ingest reruns when any file of the dataset changes.
RECORDINGS := $(DATASET)
INGEST_INPUTS := $(EXOCAL) $(shell find '$(DATASET)' -type f) $(DEVICE) $(PIPELINE)
INGEST_PIPELINE := --pipeline $(PIPELINE)
else
RECORDINGS := datasets/maestro-twin/recordings
INGEST_INPUTS := $(RECORDINGS)/manifest.json
endif

# simulate → ingest → sync → search → average → validate → sensitivity → report
$(RECORDINGS)/manifest.json: $(EXOCAL) $(COHORT) $(DEVICE)
	$(call timed,simulate,rm -rf $(RECORDINGS) && $(EXOCAL) simulate --cohort $(COHORT) --out $(RECORDINGS))

$(BUILD)/ingest.stamp: $(INGEST_INPUTS)
	$(call timed,ingest,rm -rf $(BUILD)/subjects && $(EXOCAL) ingest --dataset '$(RECORDINGS)' --out $(BUILD)/subjects --device $(DEVICE) $(INGEST_PIPELINE) && touch $@)

$(BUILD)/sync.stamp: $(BUILD)/ingest.stamp
	$(call timed,sync,$(EXOCAL) sync --build $(BUILD)/subjects --device $(DEVICE) && touch $@)

# The search in SHARDS shards, merged into search.json exactly as one process would write
# it; timing lines search-IofN and merge. One process by default: it already uses every
# core (rayon), and each extra shard reloads the subjects.
SHARDS ?= 1
SHARD_FILES := $(foreach i,$(shell seq 1 $(SHARDS)),$(BUILD)/shards/search-$(i)of$(SHARDS).json)

$(BUILD)/shards/search-%of$(SHARDS).json: $(BUILD)/sync.stamp $(PIPELINE)
	$(call timed,search-$*of$(SHARDS),$(EXOCAL) search --build $(BUILD)/subjects --pipeline $(PIPELINE) --shard $*/$(SHARDS) --out $@ --quiet)

$(BUILD)/search.json: $(SHARD_FILES)
	$(call timed,merge,$(EXOCAL) merge $^ --out $@)

$(BUILD)/average.json: $(BUILD)/search.json
	$(call timed,average,$(EXOCAL) average --search $< --out $@)

$(REPORTS)/summary.json: $(BUILD)/average.json $(BUILD)/search.json $(PIPELINE)
	$(call timed,validate,$(EXOCAL) validate --build $(BUILD)/subjects --pipeline $(PIPELINE) --search $(BUILD)/search.json --average $(BUILD)/average.json --out $(BUILD)/validate.json --summary $@)

$(REPORTS)/sensitivity.json: $(EXOCAL) $(DEVICE) $(PIPELINE)
	$(call timed,sensitivity,$(EXOCAL) sensitivity --device $(DEVICE) --pipeline $(PIPELINE) --out $@)

# The twin self-check of the standard errors (reads the twin's truth/, not a pipeline stage).
$(REPORTS)/twin_check.json: $(REPORTS)/summary.json $(RECORDINGS)/manifest.json
	$(call timed,twin-check,$(EXOCAL) twin-check --build $(BUILD)/subjects --dataset $(RECORDINGS) --pipeline $(PIPELINE) --weights $(REPORTS)/optimal_weights.json --out $@)

# The paper's own configuration (pipelines/paper-exact.toml) beside ours, and where its solver stopped.
PAPER_EXACT := pipelines/paper-exact.toml
PE_BUILD    := $(BUILD)/paper-exact
PE_REPORTS  := $(REPORTS)/paper-exact

$(PE_BUILD)/search.json: $(BUILD)/sync.stamp $(PAPER_EXACT)
	@mkdir -p $(PE_BUILD)
	$(call timed,pe-search,$(EXOCAL) search --build $(BUILD)/subjects --pipeline $(PAPER_EXACT) --out $@)

$(PE_BUILD)/average.json: $(PE_BUILD)/search.json
	$(call timed,pe-average,$(EXOCAL) average --search $< --out $@)

$(PE_REPORTS)/summary.json: $(PE_BUILD)/average.json $(PE_BUILD)/search.json $(PAPER_EXACT)
	@mkdir -p $(PE_REPORTS)
	$(call timed,pe-validate,$(EXOCAL) validate --build $(BUILD)/subjects --pipeline $(PAPER_EXACT) --search $(PE_BUILD)/search.json --average $(PE_BUILD)/average.json --out $(PE_BUILD)/validate.json --summary $@)

$(PE_REPORTS)/solver_gap.json: $(PE_BUILD)/average.json $(PE_BUILD)/search.json $(PAPER_EXACT)
	@mkdir -p $(PE_REPORTS)
	$(call timed,pe-gap,$(EXOCAL) solver-gap --build $(BUILD)/subjects --pipeline $(PAPER_EXACT) --search $(PE_BUILD)/search.json --average $(PE_BUILD)/average.json --out $@)

# The solver sweep's committed results (make solver-sweep) close the report when present.
# Read when present but not a prerequisite: `make reproduce` must never remake them
# because a stage they were computed from is newer (in a fresh clone build/ always is; the
# sweep takes 1.5 h). `make solver-sweep` redraws the report itself.
SWEEP_JSON := $(wildcard $(REPORTS)/solver_sweep.json)

$(REPORTS)/paper_exact.md: $(REPORTS)/summary.json $(PE_REPORTS)/summary.json $(PE_REPORTS)/solver_gap.json $(PUBLISHED)
	$(call timed,pe-report,$(EXOCAL) paper-exact-report --summary $(REPORTS)/summary.json --paper-exact $(PE_REPORTS)/summary.json --gap $(PE_REPORTS)/solver_gap.json --published $(PUBLISHED) $(if $(SWEEP_JSON),--sweep $(SWEEP_JSON)) --out $@)

# The page shows or links the separate targets' results when present (make extended,
# make solver-sweep): read, not prerequisites, like the sweep's above; those targets
# redraw the page.

# The report's 3-D replays (exocal view, docs/formats.md §7): S6, the subject of Figs. 9 and
# 10, calibrated with the averaged optimal weights as `exocal calibrate` does; its pinch and
# one task trial under reports/replay/, linked from index.html.
REPLAY_SUBJECT := S6
REPLAY_TRIALS  := pinch index_mcp_pip_r1
REPLAYS := $(foreach t,$(REPLAY_TRIALS),$(REPORTS)/replay/$(REPLAY_SUBJECT)-$(t).html)
REPLAY_LINKS := $(BUILD)/replay/$(REPLAY_SUBJECT)-optimal.json

$(REPLAY_LINKS): $(REPORTS)/summary.json $(RECORDINGS)/manifest.json
	@mkdir -p $(@D)
	$(EXOCAL) -q calibrate --device $(DEVICE) --flat $(RECORDINGS)/$(REPLAY_SUBJECT)/exo/flat.csv --mcp $(RECORDINGS)/$(REPLAY_SUBJECT)/exo/mcp_flexion.csv \
	  --weights $(REPORTS)/optimal_weights.json --pipeline $(PIPELINE) \
	  --hand-length-cm $$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["hand_length_cm"])' $(RECORDINGS)/$(REPLAY_SUBJECT)/subject.json) -o $@

$(REPORTS)/replay/$(REPLAY_SUBJECT)-%.html: $(REPLAY_LINKS) $(BUILD)/sync.stamp
	@mkdir -p $(@D)
	$(call timed,replay-$*,$(EXOCAL) -q view --device $(DEVICE) --links $< --build $(BUILD)/subjects --subject $(REPLAY_SUBJECT) --trial $* --compare nominal adaptive --pipeline $(PIPELINE) -o $@)

# A lab's dataset has no truth to check against: no twin-check; the replays are the twin's S6.
REPORT_INPUTS := $(REPORTS)/summary.json $(REPORTS)/sensitivity.json $(PUBLISHED) $(if $(DATASET),,$(REPORTS)/twin_check.json $(REPLAYS))

$(REPORTS)/index.html: $(REPORT_INPUTS)
	$(call timed,report,$(EXOCAL) report --summary $(REPORTS)/summary.json --sensitivity $(REPORTS)/sensitivity.json --published $(PUBLISHED) --out $(REPORTS) > /dev/null)

# Beyond the paper: the study on N twin cohorts differing only in the cohort
# seed (pipeline [cohorts]) and the error budget (pipeline [error_budget]); each reruns
# simulate → … → validate per run (a timing line per run and stage on stderr) and then
# the report, which picks up reports/cohorts.json and reports/error_budget.json.
$(REPORTS)/cohorts.json: $(EXOCAL) $(COHORT) $(DEVICE) $(PIPELINE)
	$(call timed,cohorts,$(EXOCAL) cohorts --pipeline $(PIPELINE) --work $(BUILD)/cohorts --out $@)

$(REPORTS)/error_budget.json: $(EXOCAL) $(COHORT) $(DEVICE) $(PIPELINE)
	$(call timed,error-budget,$(EXOCAL) error-budget --pipeline $(PIPELINE) --work $(BUILD)/error_budget --out $@)

# The adaptive filter with the twin's slippage off: adaptive − Opt. per subject,
# bound 0.1° / 0.1 mm (exit 1 above it) → reports/adaptive_no_slippage.json, and the report.
$(REPORTS)/adaptive_no_slippage.json: $(EXOCAL) $(COHORT) $(DEVICE) $(PIPELINE)
	$(call timed,adaptive-no-slippage,$(EXOCAL) adaptive-no-slippage --pipeline $(PIPELINE) --work $(BUILD)/adaptive_no_slippage --out $@)

# Which links the online filter should follow: the default study validated once
# per choice of `[study.adapt] links` → reports/adaptive_links.md (scripts/adaptive-links.py).
$(REPORTS)/adaptive_links.md: $(BUILD)/average.json $(BUILD)/search.json $(PIPELINE) scripts/adaptive-links.py
	$(call timed,adaptive-links,python3 scripts/adaptive-links.py $(EXOCAL) $(BUILD) $@)

adaptive-links: $(REPORTS)/adaptive_links.md

adaptive-no-slippage: $(REPORTS)/adaptive_no_slippage.json $(REPORTS)/index.html
	@rm -f $(REPORTS)/index.html && $(MAKE) --no-print-directory $(REPORTS)/index.html timings

cohorts: $(REPORTS)/cohorts.json $(REPORTS)/index.html
	@rm -f $(REPORTS)/index.html && $(MAKE) --no-print-directory $(REPORTS)/index.html timings

error-budget: $(REPORTS)/error_budget.json $(REPORTS)/index.html
	@rm -f $(REPORTS)/index.html && $(MAKE) --no-print-directory $(REPORTS)/index.html timings

# The twin's study with the paper-exact configuration beside it; a lab's dataset alone.
reproduce: $(REPORTS)/index.html $(if $(DATASET),,$(REPORTS)/paper_exact.md)
	@$(MAKE) --no-print-directory timings

# Per stage, then the default study (pipelines/paper.toml) and the paper-exact
# configuration, each summed over its stages (cohorts and error-budget stand alone).
timings:
	@echo "stage timings (wall, this run or the last run that rebuilt the stage):"
	@cat $(TIMINGS)/*.txt 2>/dev/null || true
	@cat $(TIMINGS)/*.txt 2>/dev/null | awk -v of="of$(SHARDS)$$" '$$1 ~ /^pe-/ { pe += $$2; next } \
	  $$1 ~ /^search-/ && $$1 !~ of { next } \
	  $$1 ~ /^ext-/ { next } \
	  $$1 != "cohorts" && $$1 != "error-budget" && $$1 != "adaptive-no-slippage" && $$1 != "adaptive-links" { study += $$2 } \
	  END { printf "%-28s %7.3f s\n%-28s %7.3f s\n", "default study (paper.toml)", study, "paper-exact configuration", pe }'

# The twin's seven subjects recorded as a lab's acquisition writes them (raw 12-bit counts
# under its own labels, pipelines/devices/maestro-lab.toml; docs/formats.md §6.1) through
# simulate → … → validate beside the same study in degrees: links within 1e-6 mm, MAEs
# within 1e-6 (scripts/lab-formats-counts.sh → build/lab-formats/counts/comparison.json).
lab-formats-counts: $(EXOCAL)
	scripts/lab-formats-counts.sh

# Same inputs, same bytes from any folder: `make reproduce` in two copies of the
# repository, one below a folder with a space in its name, reports/ compared byte for byte
# (timings.json aside): scripts/reproduce-elsewhere.sh (~6 min; not part of `make test`,
# whose reduced-study test checks the same on pipelines/ci.toml).
test-reproducible: $(EXOCAL)
	scripts/reproduce-elsewhere.sh

# The Rust suite, then the Python package and the LSL loopback tests (a venv under
# target/ with maturin, numpy, pandas, polars, pytest and pylsl from PyPI; the wheel
# built from source): scripts/python-test.sh; then the LaTeX tables' widths and the
# committed report in headless Chromium.
test:
	$(CARGO) test --release --locked
	scripts/python-test.sh
	scripts/latex-test.sh
	scripts/report-browser-test.sh
	scripts/view-browser-test.sh

# Clippy with warnings as errors (a check build of its own, so not part of `make test`):
# the default members, then the Python binding on its own (its tree has no polars, so
# polars is checked once, in the first run); and no function over 120 lines outside
# tests (scripts/fn-length.py).
lint:
	$(CARGO) clippy --release --locked --all-targets -- -D warnings
	$(CARGO) clippy --release --locked -p exocal-python --all-targets -- -D warnings
	python3 scripts/fn-length.py --self-test && python3 scripts/fn-length.py

# The report's LaTeX tables fit an article's text width (pdflatex, installed with apt when
# root and missing: ~45 s once, then < 1 s): part of `make test`.
test-latex:
	scripts/latex-test.sh

# reports/index.html in headless Chromium at 1280 px: no horizontal scroll, no text under
# 11 px, every image loaded (chromium installed with apt when root and missing: ~1 min and
# ~290 MB once, then ~5 s): part of `make test`.
test-report:
	scripts/report-browser-test.sh

# Replay pages of exocal view in headless Chromium: no console error, no network request,
# WebGL, deep links, play, slider, toggles; frames per second while playing (~1 min):
# part of `make test`.
test-view:
	scripts/view-browser-test.sh

# The Python benches: exocal.track throughput (1 M rows) and the LSL latency at 500 Hz.
bench-python: $(EXOCAL)
	scripts/python-test.sh --co -q > /dev/null
	target/py/bin/python python/bench/track_throughput.py
	LSLAPICFG=python/tests/lsl_api.cfg target/py/bin/python python/bench/lsl_latency.py

# Beyond the paper (docs/protocol.md §3.3): the twin recorded with the extended
# protocol (docs/twin.md §5.8), ingested and synced, then the design, search, average and
# validation against the paper protocol's optimal weights → reports/protocol.{json,md}.
EXT_BUILD := $(BUILD)/extended
EXTENDED  := pipelines/extended.toml

$(EXT_BUILD)/recordings/manifest.json: $(EXOCAL) $(COHORT) $(DEVICE)
	$(call timed,ext-simulate,rm -rf $(EXT_BUILD)/recordings && $(EXOCAL) simulate --cohort $(COHORT) --protocol extended --out $(EXT_BUILD)/recordings)

$(EXT_BUILD)/sync.stamp: $(EXT_BUILD)/recordings/manifest.json
	$(call timed,ext-ingest,rm -rf $(EXT_BUILD)/subjects && $(EXOCAL) ingest --dataset $(EXT_BUILD)/recordings --out $(EXT_BUILD)/subjects --device $(DEVICE) && $(EXOCAL) sync --build $(EXT_BUILD)/subjects --device $(DEVICE) && touch $@)

$(REPORTS)/protocol.json: $(EXT_BUILD)/sync.stamp $(EXTENDED) $(REPORTS)/optimal_weights.json
	$(call timed,ext-study,$(EXOCAL) extended --build $(EXT_BUILD)/subjects --dataset $(EXT_BUILD)/recordings --pipeline $(EXTENDED) --paper-weights $(REPORTS)/optimal_weights.json --out $(REPORTS))

extended: $(REPORTS)/protocol.json $(REPORTS)/index.html
	@rm -f $(REPORTS)/index.html && $(MAKE) --no-print-directory $(REPORTS)/index.html
	@cat $(TIMINGS)/ext-*.txt

bench:
	$(CARGO) bench --locked

# The exo CSV reader on 1,000,000 rows (the example lab's recorded rows and the twin's),
# its number parser (fast_float2) beside the hand-written decimal parser it replaced.
bench-exo-csv:
	$(CARGO) bench --locked --bench exo_csv

# The XDF reader on a 30-minute session (exo 500 Hz × 13 channels, mocap 120 Hz × 11
# markers, events, ClockOffset chunks): criterion for exocal (benches/xdf.rs writes the
# file to target/bench-xdf/), then pyxdf's load_xdf on the same file in a venv under
# target/ (benches/pyxdf_peer.sh), which prints both medians and their ratio.
bench-xdf:
	$(CARGO) bench --locked --bench xdf
	benches/pyxdf_peer.sh

# The twin's seven subjects as XDF sessions through ingest → sync → search → average →
# validate (pipelines/paper.toml), against the same twin as exo CSV + C3D files: the MAE
# differences and the clock's sync offsets against the twin's truth (tests/suite/lab_xdf.rs;
# CI runs the reduced study of the same test).
lab-formats-xdf:
	$(CARGO) test --release --locked --test suite -- lab_xdf:: --ignored --nocapture

# The solver sweep (pipelines/solver-sweep.toml): search → average → validate at
# 500 draws under each solver configuration, and where each one stopped against the
# minimum of its own cost → reports/solver_sweep.{json,md}, figures/solver_sweep.{svg,png}.
# About 1.5 h on two cores; not part of `make reproduce`.
SWEEP := pipelines/solver-sweep.toml

$(REPORTS)/solver_sweep.json: $(BUILD)/sync.stamp $(SWEEP) $(PIPELINE) $(PAPER_EXACT)
	$(call timed,solver-sweep,$(EXOCAL) solver-sweep --build $(BUILD)/subjects --sweep $(SWEEP) --out $@)

solver-sweep: $(REPORTS)/solver_sweep.json $(PUBLISHED)
	$(EXOCAL) solver-sweep-report --sweep $(REPORTS)/solver_sweep.json --published $(PUBLISHED) --out $(REPORTS)
	@rm -f $(REPORTS)/paper_exact.md && $(MAKE) --no-print-directory $(REPORTS)/paper_exact.md
	@rm -f $(REPORTS)/index.html && $(MAKE) --no-print-directory $(REPORTS)/index.html
	@cat $(TIMINGS)/solver-sweep.txt

# The study on a SLURM cluster (pipelines/slurm/): submit the dependency chain, print job ids.
CLUSTER_CONF ?= pipelines/slurm/cluster.conf

slurm: $(EXOCAL)
	@pipelines/slurm/submit.sh $(CLUSTER_CONF)

# A single-node SLURM cluster on the local machine runs the reduced study; its summary must
# equal a local run's. Installs slurm-wlm and munge with apt-get if missing (needs root).
test-slurm: $(EXOCAL)
	pipelines/slurm/test-slurm.sh

# Twin validation (reads the twin's truth/, so it is no pipeline stage): the adaptive
# filter's v1 estimate against the true slip → reports/figures/adaptive_drift.{svg,png}.
twin-check: $(REPORTS)/summary.json
	$(CARGO) test --release --locked --test suite -- twin_check:: --ignored --nocapture

# The example lab dataset, regenerated from the twin (tests/suite/example_lab.rs writes it when
# blessed and checks it byte for byte otherwise): P01 one XDF session, P02 exo CSVs beside
# QTM TSV exports, both in raw counts with pipelines/devices/maestro-lab.toml; one
# `simulate --format` run per format (docs/formats.md §6.2).
example-lab:
	EXOCAL_BLESS=1 $(CARGO) test --release --locked --test suite -- example_lab::

clean-build:
	rm -rf $(BUILD)

# The twin's subjects in each lab mocap format through ingest → sync → search → average →
# validate, each summary's links and MAEs against the native run's (scripts/lab-formats.sh).
lab-formats: $(EXOCAL)
	EXOCAL=$(EXOCAL) COHORT=$(COHORT) DEVICE=$(DEVICE) scripts/lab-formats.sh $(PIPELINE) $(BUILD)/lab-formats
