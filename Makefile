# exocal — the paper study as Make targets over stage files: an edit reruns only what
# depends on it. `make reproduce` runs every stage and prints a timing line per stage.
#
#   make reproduce   simulate → ingest → sync → search → average → validate → sensitivity → report
#   make test        the test suite (what CI runs)
#   make bench       criterion benches

SHELL    := /bin/bash
CARGO    ?= cargo
EXOCAL   := target/release/exocal
DEVICE   := pipelines/devices/maestro-twin.toml
PIPELINE ?= pipelines/paper.toml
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

SOURCES := $(shell find src -name '*.rs') Cargo.toml Cargo.lock

.PHONY: reproduce test bench timings clean-build

$(EXOCAL): $(SOURCES)
	$(CARGO) build --release --locked
	@touch $@

COHORT   := datasets/maestro-twin/cohort.toml
RECORDINGS := datasets/maestro-twin/recordings
PUBLISHED := pipelines/paper-published.toml

# simulate → ingest → sync → search → average → validate → sensitivity → report
$(RECORDINGS)/manifest.json: $(EXOCAL) $(COHORT) $(DEVICE)
	$(call timed,simulate,rm -rf $(RECORDINGS) && $(EXOCAL) simulate --cohort $(COHORT) --out $(RECORDINGS))

$(BUILD)/ingest.stamp: $(RECORDINGS)/manifest.json
	$(call timed,ingest,rm -rf $(BUILD)/subjects && $(EXOCAL) ingest --dataset $(RECORDINGS) --out $(BUILD)/subjects --device $(DEVICE) && touch $@)

$(BUILD)/sync.stamp: $(BUILD)/ingest.stamp
	$(call timed,sync,$(EXOCAL) sync --build $(BUILD)/subjects --device $(DEVICE) && touch $@)

$(BUILD)/search.json: $(BUILD)/sync.stamp $(PIPELINE)
	$(call timed,search,$(EXOCAL) search --build $(BUILD)/subjects --pipeline $(PIPELINE) --out $@)

$(BUILD)/average.json: $(BUILD)/search.json
	$(call timed,average,$(EXOCAL) average --search $< --out $@)

$(REPORTS)/summary.json: $(BUILD)/average.json $(BUILD)/search.json $(PIPELINE)
	$(call timed,validate,$(EXOCAL) validate --build $(BUILD)/subjects --pipeline $(PIPELINE) --search $(BUILD)/search.json --average $(BUILD)/average.json --out $(BUILD)/validate.json --summary $@)

$(REPORTS)/sensitivity.json: $(EXOCAL) $(DEVICE) $(PIPELINE)
	$(call timed,sensitivity,$(EXOCAL) sensitivity --device $(DEVICE) --pipeline $(PIPELINE) --out $@)

$(REPORTS)/index.html: $(REPORTS)/summary.json $(REPORTS)/sensitivity.json $(PUBLISHED)
	$(call timed,report,$(EXOCAL) report --summary $(REPORTS)/summary.json --sensitivity $(REPORTS)/sensitivity.json --published $(PUBLISHED) --out $(REPORTS) > /dev/null)

reproduce: $(REPORTS)/index.html
	@$(MAKE) --no-print-directory timings

timings:
	@echo "stage timings (wall, this run or the last run that rebuilt the stage):"
	@cat $(TIMINGS)/*.txt 2>/dev/null || true

test:
	$(CARGO) test --release --locked

bench:
	$(CARGO) bench --locked

clean-build:
	rm -rf $(BUILD)
