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

$(REPORTS)/sensitivity.json: $(EXOCAL) $(DEVICE) $(PIPELINE)
	$(call timed,sensitivity,$(EXOCAL) sensitivity --device $(DEVICE) --pipeline $(PIPELINE) --out $@ --figure $(REPORTS)/figures/sensitivity)

$(REPORTS)/figures/linkage_index.svg: $(EXOCAL) $(DEVICE)
	$(call timed,draw,$(EXOCAL) draw --device $(DEVICE) --digit index --joints-deg 40$(COMMA)50 --out $(REPORTS)/figures/linkage_index && \
	  $(EXOCAL) draw --device $(DEVICE) --digit thumb --joints-deg 70$(COMMA)30$(COMMA)40 --out $(REPORTS)/figures/linkage_thumb)

reproduce: $(REPORTS)/sensitivity.json $(REPORTS)/figures/linkage_index.svg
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
