# Risk-sensitive policy search on a Barrett WAM: build, set-up, run, test, bench.
#
#   make run     set up, build, train the simulated WAM (runs/latest)
#   make test    set up, build, run every test (C units, ASan/UBSan, pytest incl. LCM + vcan HIL)
#   make bench   benchmark figures (bench/README.md)
#   make         build only (build/rt_ctrl, build/libwamsim.so, LCM bindings)
#
# Variables: BUILD (output dir), SAN (sanitizer flags), OPT, CC, CXX, PYTHON.

BUILD   ?= build
VENV    ?= .venv
PYTHON  ?= python3
CC      ?= cc
CXX     ?= g++
OPT     ?= -O2 -g
SAN     ?=
USE_WERROR ?= 1

VPY     := $(VENV)/bin/python
PKGS    := lcm ode orocos-kdl eigen3
WARN    := -Wall -Wextra $(if $(filter 1,$(USE_WERROR)),-Werror)
PKG_CFLAGS := $(shell pkg-config --cflags $(PKGS) 2>/dev/null)
PKG_LIBS   := $(shell pkg-config --libs $(PKGS) 2>/dev/null)
REAL_CFLAGS   := -std=c11 -D_GNU_SOURCE -fPIC $(OPT) $(SAN) $(WARN) -MMD -MP \
                 -Isim -Irt_ctrl -I$(BUILD)/lcmgen $(PKG_CFLAGS) $(CFLAGS)
REAL_CXXFLAGS := -std=c++17 -fPIC $(OPT) $(SAN) $(WARN) -MMD -MP \
                 -Isim -Irt_ctrl $(PKG_CFLAGS) $(CXXFLAGS)
REAL_LDFLAGS  := $(SAN) $(LDFLAGS)
LIBS    := $(PKG_LIBS) -lpthread -lm

LCM_SRCS  := $(wildcard lcmtypes/*.lcm)
LCM_NAMES := $(patsubst lcmtypes/%.lcm,%,$(LCM_SRCS))
LCM_C     := $(patsubst %,$(BUILD)/lcmgen/wamlcm_%.c,$(LCM_NAMES))
LCM_OBJS  := $(LCM_C:.c=.o)
LCM_PY_STAMP := $(BUILD)/py/.stamp

SIM_SRCS  := $(wildcard sim/*.c)
SIM_OBJS  := $(patsubst %.c,$(BUILD)/obj/%.o,$(SIM_SRCS))
RT_SRCS   := $(wildcard rt_ctrl/*.c)
RT_CXX    := $(wildcard rt_ctrl/*.cpp)
RT_OBJS   := $(patsubst %.c,$(BUILD)/obj/%.o,$(RT_SRCS)) $(patsubst %.cpp,$(BUILD)/obj/%.o,$(RT_CXX))
RT_LIB_OBJS := $(filter-out $(BUILD)/obj/rt_ctrl/main.o,$(RT_OBJS))
CTEST_SRCS := $(wildcard tests/c/test_*.c)
CTESTS     := $(patsubst tests/c/%.c,$(BUILD)/tests/%,$(CTEST_SRCS))
TOOL_SRCS  := $(wildcard tests/tools/*.c)
TOOLS      := $(patsubst tests/tools/%.c,$(BUILD)/tools/%,$(TOOL_SRCS))
CBENCH_SRCS := $(wildcard bench/*.c)
CBENCHES    := $(patsubst bench/%.c,$(BUILD)/bench/%,$(CBENCH_SRCS))

.PHONY: all setup sysdeps venv build lcmgen ctest asan-test vm-prep unit test run bench clean distclean
all: build

# The generated Python LCM types live in $(BUILD)/py; a .pth file puts them on the
# venv's path (written by whichever of venv and lcmgen runs last).
WRITE_PTH = sp=$$($(VPY) -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])') && \
	    echo "$(abspath $(BUILD)/py)" > $$sp/wamlcm_build.pth

# ---- set-up (idempotent) ---------------------------------------------------
setup: sysdeps venv
sysdeps:
	@scripts/setup_system.sh
venv: $(VENV)/.stamp
$(VENV)/.stamp: pyproject.toml
	@test -x $(VPY) || $(PYTHON) -m venv $(VENV)
	$(VPY) -m pip install -q --upgrade pip
	$(VPY) -m pip install -q -e '.[dev]'
	$(WRITE_PTH)
	@touch $@

# ---- build ------------------------------------------------------------------
build: $(BUILD)/rt_ctrl $(BUILD)/libwamsim.so $(LCM_PY_STAMP) $(TOOLS)
lcmgen: $(LCM_C) $(LCM_PY_STAMP)

$(BUILD)/lcmgen/wamlcm_%.c $(BUILD)/lcmgen/wamlcm_%.h: lcmtypes/%.lcm
	@mkdir -p $(BUILD)/lcmgen
	lcm-gen -c --c-cpath $(BUILD)/lcmgen --c-hpath $(BUILD)/lcmgen $<

$(LCM_PY_STAMP): $(LCM_SRCS)
	@mkdir -p $(BUILD)/py
	lcm-gen -p --ppath $(BUILD)/py $(LCM_SRCS)
	@if [ -x $(VPY) ]; then $(WRITE_PTH); fi
	@touch $@

# Generated code is not ours to lint.
$(BUILD)/lcmgen/%.o: $(BUILD)/lcmgen/%.c
	$(CC) -std=c11 -fPIC $(OPT) $(SAN) -w -I$(BUILD)/lcmgen $(PKG_CFLAGS) -c $< -o $@

$(BUILD)/obj/%.o: %.c | $(LCM_C)
	@mkdir -p $(dir $@)
	$(CC) $(REAL_CFLAGS) -c $< -o $@

$(BUILD)/obj/%.o: %.cpp
	@mkdir -p $(dir $@)
	$(CXX) $(REAL_CXXFLAGS) -c $< -o $@

$(BUILD)/libwamsim.a: $(SIM_OBJS)
	$(AR) rcs $@ $^

$(BUILD)/libwamsim.so: $(SIM_OBJS)
	$(CC) -shared $(REAL_LDFLAGS) -o $@ $^ $(LIBS)

$(BUILD)/rt_ctrl: $(RT_OBJS) $(LCM_OBJS) $(BUILD)/libwamsim.a
	$(CXX) $(REAL_LDFLAGS) -o $@ $^ $(LIBS)

$(BUILD)/tests/%: tests/c/%.c $(RT_LIB_OBJS) $(LCM_OBJS) $(BUILD)/libwamsim.a
	@mkdir -p $(dir $@)
	$(CC) $(REAL_CFLAGS) -c $< -o $@.o
	$(CXX) $(REAL_LDFLAGS) -o $@ $@.o $(RT_LIB_OBJS) $(LCM_OBJS) $(BUILD)/libwamsim.a $(LIBS)

$(BUILD)/tools/%: tests/tools/%.c $(RT_LIB_OBJS) $(LCM_OBJS) $(BUILD)/libwamsim.a
	@mkdir -p $(dir $@)
	$(CC) $(REAL_CFLAGS) -c $< -o $@.o
	$(CXX) $(REAL_LDFLAGS) -o $@ $@.o $(RT_LIB_OBJS) $(LCM_OBJS) $(BUILD)/libwamsim.a $(LIBS)

$(BUILD)/bench/%: bench/%.c $(RT_LIB_OBJS) $(LCM_OBJS) $(BUILD)/libwamsim.a
	@mkdir -p $(dir $@)
	$(CC) $(REAL_CFLAGS) -c $< -o $@.o
	$(CXX) $(REAL_LDFLAGS) -o $@ $@.o $(RT_LIB_OBJS) $(LCM_OBJS) $(BUILD)/libwamsim.a $(LIBS)

# ---- tests --------------------------------------------------------------------
ctest: $(CTESTS)
	@scripts/run_ctests.sh $(CTESTS)

asan-test:
	$(MAKE) BUILD=$(BUILD)/asan SAN="-fsanitize=address,undefined -fno-omit-frame-pointer" OPT="-O1 -g" ctest

unit: setup build ctest
	scripts/netns_run.sh $(VPY) -m pytest -q -m "not hil and not e2e" tests

# The hardware-in-loop tests boot a VM when this kernel has no CAN; its kernel package
# is fetched here, outside the loopback-only namespace the tests run in.
vm-prep: setup
	@if [ -d /sys/module/vcan ] || modprobe -q vcan 2>/dev/null; then :; else scripts/vm_run.sh -F; fi

test: setup build ctest asan-test vm-prep
	scripts/netns_run.sh $(VPY) -m pytest -q tests

# ---- main job -------------------------------------------------------------------
run: setup build
	scripts/run_default.sh

# The Python part of `make soak` (long runs, figures printed): fuzzing 10^6 inputs per
# Python target, the kill -9 soak of learner train. `soak` only depends on it, so the
# target can gather other parts with their own recipe.
.PHONY: soak soak-py
soak: soak-py
soak-py: setup build
	scripts/soak_py.sh

bench: setup build $(CBENCHES)
	scripts/netns_run.sh bench/run.sh $(BUILD)

clean:
	rm -rf $(BUILD)
distclean: clean
	rm -rf $(VENV)

-include $(shell find $(BUILD) -name '*.d' 2>/dev/null)
