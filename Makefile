# hiscli batch.
#   make all   set up the environment and reproduce the paper's tables and figures into results/
#   make test  set up the environment and run the tests
#   make check the tests without the slow ones (the developer's loop)
#   (both first check the layers of docs/architecture.md: lint-imports, the contract in pyproject.toml)
# Every target is skipped when its inputs (config, data, package sources) have not changed.
PYTHON  ?= $(shell command -v python3.11 || command -v python3)
VENV    := .venv
BIN     := $(VENV)/bin
HIS     := $(BIN)/his
CONFIG  := configs/uts-halfcar.yaml
PAPER   := data/paper-table3.csv
RESULTS := results
STAMP   := $(VENV)/.installed
SRC     := $(shell find hiscli -name '*.py' 2>/dev/null) pyproject.toml
DEPS    := $(STAMP) $(CONFIG) $(SRC)

RIGDATA := rig_data
NOMINAL := $(RIGDATA)/nominal

CAMPAIGNS := nominal top_mount_compliance valve_nonlinearity coulomb_friction gas_polytropic fluid_compliance
DIAGNOSES := $(foreach c,$(CAMPAIGNS),$(RESULTS)/diagnose/$(c)/summary.json)
REPORT  := $(RESULTS)/report/report.html

.PHONY: all setup test check predict table3 table4 figures diagnose fullcar report rig-data lint bench clean

all: predict table3 table4 diagnose fullcar report

setup: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@

# tests run on every core (pytest-xdist; a module's tests stay on one worker, sharing its fixtures; the
# longest modules first, in the order of tests/conftest.py LONGEST_FIRST)
test: $(STAMP)
	$(BIN)/lint-imports --no-cache --no-logo
	$(BIN)/python -m pytest -q -n auto --dist loadfile --no-loadscope-reorder

# the developer's loop: everything but the tests marked slow (make test runs those too)
check: $(STAMP)
	$(BIN)/lint-imports --no-cache --no-logo
	$(BIN)/python -m pytest -q -m "not slow" -n auto --dist loadfile --no-loadscope-reorder

lint: $(STAMP)
	$(BIN)/ruff check hiscli tests benchmarks

bench: $(STAMP)
	$(BIN)/python benchmarks/run_all.py

# --- model predictions ------------------------------------------------------------------------
PREDICT_TABLE3 := $(foreach n,1 2 3,$(RESULTS)/predict/table3-mc$(n)/summary.json)
PREDICT_MC4    := $(RESULTS)/predict/mc4-anti-oppositional/summary.json \
                  $(RESULTS)/predict/mc4-anti-synchronous/summary.json

predict: $(PREDICT_TABLE3) $(PREDICT_MC4)

$(RESULTS)/predict/table3-mc%/summary.json: $(DEPS) $(PAPER)
	$(HIS) predict $(CONFIG) --mass-config $* --arrangement anti-oppositional --pressure "10 bar" \
	    --measured-modes $(PAPER) --out $(@D) --force

$(RESULTS)/predict/mc4-%/summary.json: $(DEPS)
	$(HIS) predict $(CONFIG) --mass-config 4 --arrangement $* \
	    --pressure "15 bar" --pressure "20 bar" --pressure "25 bar" --out $(@D) --force

# --- virtual-rig data (committed; regenerated only when missing, or by `make rig-data`) -----------
$(RIGDATA)/README.md:
	$(BIN)/python -m hiscli.rig.campaign $(RIGDATA)

rig-data: $(STAMP)
	$(BIN)/python -m hiscli.rig.campaign $(RIGDATA)

# --- Table 3: free vibration, from the paper's numbers and from the virtual rig's decays ----------
table3: $(RESULTS)/fit-free/paper/summary.json $(RESULTS)/fit-free/rig-nominal/summary.json

$(RESULTS)/fit-free/paper/summary.json: $(DEPS) $(PAPER)
	$(HIS) fit-free $(CONFIG) $(PAPER) --free cylinder.bore,accumulator.gas_volume --out $(@D) --force

$(RESULTS)/fit-free/rig-nominal/summary.json: $(DEPS) $(RIGDATA)/README.md
	$(HIS) fit-free $(CONFIG) $(NOMINAL)/free-decay_*.h5 --out $(@D) --force

# --- Table 4 and Figures 7-10: forced vibration on the virtual rig's sweeps ------------------------
table4 figures: $(RESULTS)/fit-forced/rig-nominal/summary.json $(RESULTS)/fit-forced/rig-nominal-df/summary.json

$(RESULTS)/fit-forced/rig-nominal/summary.json: $(DEPS) $(RIGDATA)/README.md
	$(HIS) fit-forced $(CONFIG) $(NOMINAL)/stepped-sine_*.h5 --out $(@D) --force

$(RESULTS)/fit-forced/rig-nominal-df/summary.json: $(DEPS) $(RIGDATA)/README.md
	$(HIS) fit-forced $(CONFIG) $(NOMINAL)/stepped-sine_*20bar.h5 --describing-functions \
	    --out $(@D) --force

# --- a diagnosis of every campaign (each with one hidden effect, and the nominal control) -----------
diagnose: $(DIAGNOSES)

$(RESULTS)/diagnose/%/summary.json: $(DEPS) $(RIGDATA)/README.md
	$(HIS) diagnose $(CONFIG) $(RIGDATA)/$*/*.h5 --out $(@D) --force

# --- a full car on the virtual four-post rig (synthetic; docs/vehicles.md) ---------------------------
# decays pushed at each station and bounce, roll, pitch and warp sweeps at 20 bar, nominal and with dry
# friction hidden in every strut; fitted (fit-free, fit-forced) and diagnosed
FULLCAR  := configs/vehicles/fullcar-roll-his.yaml
CARRIG   := $(RESULTS)/fullcar-rig
CAR_FRICTION := 10 N
PATTERNS := bounce roll pitch warp
CARSWEEP  = $(foreach d,$(PATTERNS),$(CARRIG)/$(1)/$(d)_20bar.h5)
FULLCAR_DIAG := $(RESULTS)/diagnose/fullcar-nominal/summary.json $(RESULTS)/diagnose/fullcar-friction/summary.json
FULLCAR_OUT := $(RESULTS)/fit-free/fullcar/summary.json $(RESULTS)/fit-forced/fullcar/summary.json $(FULLCAR_DIAG)

fullcar: $(FULLCAR_OUT)

$(CARRIG)/nominal/decay_20bar.h5: $(DEPS) $(FULLCAR)
	$(HIS) simulate $(FULLCAR) --kind free-decay --pressure "20 bar" --seed 1 --out $@ --force

$(CARRIG)/nominal/%_20bar.h5: $(DEPS) $(FULLCAR)
	$(HIS) simulate $(FULLCAR) --kind stepped-sine --drive $* --pressure "20 bar" --seed 2 --out $@ --force

$(CARRIG)/friction/%_20bar.h5: $(DEPS) $(FULLCAR)
	$(HIS) simulate $(FULLCAR) --kind stepped-sine --drive $* --pressure "20 bar" --seed 3 \
	    --effect "coulomb_friction:force=$(CAR_FRICTION)" --out $@ --force

$(RESULTS)/fit-free/fullcar/summary.json: $(CARRIG)/nominal/decay_20bar.h5
	$(HIS) fit-free $(FULLCAR) $< --out $(@D) --force

$(RESULTS)/fit-forced/fullcar/summary.json: $(call CARSWEEP,nominal)
	$(HIS) fit-forced $(FULLCAR) $(call CARSWEEP,nominal) --out $(@D) --force

$(FULLCAR_DIAG): $(RESULTS)/diagnose/fullcar-%/summary.json: $(call CARSWEEP,nominal) $(call CARSWEEP,friction)
	$(HIS) diagnose $(FULLCAR) $(call CARSWEEP,$*) --out $(@D) --force

# --- the report: one self-contained HTML page (and a Markdown twin) over results/ ------------------
report: $(REPORT)

$(REPORT): $(PREDICT_TABLE3) $(PREDICT_MC4) $(RESULTS)/fit-free/paper/summary.json \
           $(RESULTS)/fit-free/rig-nominal/summary.json $(RESULTS)/fit-forced/rig-nominal/summary.json \
           $(RESULTS)/fit-forced/rig-nominal-df/summary.json $(DIAGNOSES) $(FULLCAR_OUT)
	$(HIS) report $(RESULTS) --out $(@D) --force

clean:
	rm -rf $(RESULTS)
