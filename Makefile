# emden — build, test, demo and benchmark entry points (see README.md).

CXX      ?= g++
# Analysis needs Debian's numpy/h5py/scipy/matplotlib: use the system interpreter,
# not whatever python3 comes first on PATH.
PYTHON   ?= /usr/bin/python3
# HDF5's flavour is named: plain `hdf5` follows a Debian alternatives link that switches to
# the MPI build as soon as libhdf5-openmpi-dev is installed.
PKGS     := hdf5-serial gsl fftw3 eigen3 tomlplusplus

DEB_PACKAGES := g++ make pkg-config libopenmpi-dev openmpi-bin libhdf5-dev libhdf5-openmpi-dev libgsl-dev libfftw3-dev libeigen3-dev \
                libtomlplusplus-dev libcli11-dev nlohmann-json3-dev libgtest-dev python3-numpy python3-h5py python3-scipy \
                python3-matplotlib python3-yt paraview python3-paraview xvfb ffmpeg \
                python3-sphinx python3-myst-parser furo

GIT_REV  := $(shell git rev-parse --short HEAD 2>/dev/null || echo unknown)$(shell git diff --quiet HEAD -- src 2>/dev/null || echo -modified)
VERSION  := 0.1.0

PKG_CFLAGS := $(shell pkg-config --cflags $(PKGS) 2>/dev/null)
PKG_LIBS   := $(shell pkg-config --libs $(PKGS) 2>/dev/null)
# The MPI build writes its files collectively with parallel HDF5: the openmpi flavour, named.
MPI_PKGS       := $(subst hdf5-serial,hdf5-openmpi,$(PKGS))
MPI_PKG_CFLAGS := $(shell pkg-config --cflags $(MPI_PKGS) 2>/dev/null)
MPI_PKG_LIBS   := $(shell pkg-config --libs $(MPI_PKGS) 2>/dev/null)

WARN     := -Wall -Wextra
# No -ffast-math: results must be bitwise reproducible and IEEE-exact for restarts.  No
# implicit fused multiply-adds anywhere (-ffp-contract=off): the SIMD copies of the inner
# loops must do the scalar operations (explicit ones are written vfma), and so must the
# scalar code they are compared with, even when OPTFLAGS adds -march=native.
COREFLAGS = -std=c++17 $(WARN) -ffp-contract=off -fopenmp -Isrc -I. -Ibuild -DEMDEN_VERSION='"$(VERSION)"'
BASEFLAGS = $(COREFLAGS) $(PKG_CFLAGS)
OPTFLAGS ?= -O3 -g
SANFLAGS := -O1 -g -fno-omit-frame-pointer -fsanitize=address,undefined -fno-sanitize-recover=undefined

LIB_SRC  := $(filter-out src/main.cpp,$(shell find src ics -name '*.cpp' | sort))
TEST_SRC := $(shell find tests/unit -name '*.cpp' | sort)
BENCH_SRC:= $(shell find bench -name '*.cpp' | sort)

REL := build/release
SAN := build/sanitize
MPIB := build/mpi
# `make MPI=1` builds bin/emden with mpicxx (EMDEN_MPI; objects in build/mpi); plain `make`
# the OpenMP-only binary (serial HDF5); the MPI build links parallel HDF5 (hdf5-openmpi) and
# its ranks write each snapshot and restart file together (MPI-IO, collective).
MPICXX ?= mpicxx
MPI ?= 0
HAVE_MPICXX := $(shell command -v $(MPICXX) >/dev/null 2>&1 && echo 1)

REL_LIB_OBJ := $(LIB_SRC:%.cpp=$(REL)/%.o)
SAN_LIB_OBJ := $(LIB_SRC:%.cpp=$(SAN)/%.o)
MPI_LIB_OBJ := $(LIB_SRC:%.cpp=$(MPIB)/%.o)

.PHONY: FORCE all deps test unit validation mpi-test demo bench sanitize clean params-table docs

all: bin/emden

# ---------------------------------------------------------------- build rules
$(REL)/%.o: %.cpp
	@mkdir -p $(dir $@)
	$(CXX) $(BASEFLAGS) -DEMDEN_BUILD_FLAGS='"$(OPTFLAGS)"' $(OPTFLAGS) -MMD -MP -c $< -o $@

$(SAN)/%.o: %.cpp
	@mkdir -p $(dir $@)
	$(CXX) $(BASEFLAGS) -DEMDEN_BUILD_FLAGS='"sanitize"' $(SANFLAGS) -MMD -MP -c $< -o $@

# The MPI objects are rebuilt when their compiler flags change (build/mpi/flags records them):
# objects built against another HDF5 flavour's headers must not be mixed in.
$(MPIB)/flags: FORCE
	@mkdir -p $(MPIB)
	@echo '$(MPICXX) $(COREFLAGS) $(MPI_PKG_CFLAGS) $(OPTFLAGS)' > $@.tmp
	@cmp -s $@.tmp $@ || mv $@.tmp $@
	@rm -f $@.tmp

$(MPIB)/%.o: %.cpp $(MPIB)/flags
	@mkdir -p $(dir $@)
	$(MPICXX) $(COREFLAGS) $(MPI_PKG_CFLAGS) -DEMDEN_MPI -DOMPI_SKIP_MPICXX -DEMDEN_BUILD_FLAGS='"$(OPTFLAGS) MPI"' $(OPTFLAGS) -MMD -MP -c $< -o $@

$(MPIB)/emden: $(MPI_LIB_OBJ) $(MPIB)/src/main.o
	$(MPICXX) -fopenmp $(OPTFLAGS) $^ -o $@ $(MPI_PKG_LIBS)

# The MPI unit tests (tests/mpi_unit: the distributed state against one process, in one
# program under mpirun; run by tests/mpi/run_mpi.sh).
MPI_TEST_SRC := $(shell find tests/mpi_unit -name '*.cpp' 2>/dev/null | sort)
$(MPIB)/mpi_unit_tests: $(MPI_LIB_OBJ) $(MPI_TEST_SRC:%.cpp=$(MPIB)/%.o)
	$(MPICXX) -fopenmp $(OPTFLAGS) $^ -o $@ $(MPI_PKG_LIBS) -lgtest -lpthread

# bin/emden is relinked whenever MPI= changes (build/flavour records the last one).
build/flavour: FORCE
	@mkdir -p build
	@echo "$(MPI)" > $@.tmp
	@cmp -s $@.tmp $@ || mv $@.tmp $@
	@rm -f $@.tmp
ifeq ($(MPI),1)
bin/emden: $(MPIB)/emden build/flavour
	@mkdir -p bin
	cp $(MPIB)/emden $@
else
bin/emden: $(REL_LIB_OBJ) $(REL)/src/main.o build/flavour
	@mkdir -p bin
	$(CXX) -fopenmp $(OPTFLAGS) $(REL_LIB_OBJ) $(REL)/src/main.o -o $@ $(PKG_LIBS)
endif

$(REL)/unit_tests: $(REL_LIB_OBJ) $(TEST_SRC:%.cpp=$(REL)/%.o)
	$(CXX) -fopenmp $(OPTFLAGS) $^ -o $@ $(PKG_LIBS) -lgtest_main -lgtest -lpthread

$(SAN)/unit_tests: $(SAN_LIB_OBJ) $(TEST_SRC:%.cpp=$(SAN)/%.o)
	$(CXX) -fopenmp $(SANFLAGS) $^ -o $@ $(PKG_LIBS) -lgtest_main -lgtest -lpthread

$(REL)/bench_emden: $(REL_LIB_OBJ) $(BENCH_SRC:%.cpp=$(REL)/%.o)
	$(CXX) -fopenmp $(OPTFLAGS) $^ -o $@ $(PKG_LIBS)

-include $(shell find build -name '*.d' 2>/dev/null)

# The git revision lives in a generated header that is rewritten only when it changes, so
# a new commit rebuilds build_info.o (and nothing else).
build/emden_build_info.h: FORCE
	@mkdir -p build
	@echo '#define EMDEN_GIT_REV "$(GIT_REV)"' > $@.tmp
	@cmp -s $@.tmp $@ || mv $@.tmp $@
	@rm -f $@.tmp
$(REL)/src/util/build_info.o $(SAN)/src/util/build_info.o $(MPIB)/src/util/build_info.o: build/emden_build_info.h
FORCE:

# ---------------------------------------------------------------- commands
deps:
	@if [ "$$(id -u)" = "0" ]; then \
	  DEBIAN_FRONTEND=noninteractive apt-get update -q && \
	  DEBIAN_FRONTEND=noninteractive apt-get install -y -q $(DEB_PACKAGES); \
	else \
	  echo "make deps needs root; run:"; \
	  echo "  sudo apt-get install -y $(DEB_PACKAGES)"; exit 1; \
	fi

# The CLI tests run bin/emden, so `make unit` builds it; tests/run_unit.sh fails the run if
# any test skips without a documented reason (tests/unit/allowed_skips.txt).
unit: $(REL)/unit_tests bin/emden
	OMP_NUM_THREADS=2 OMP_WAIT_POLICY=PASSIVE EMDEN_BIN=$(CURDIR)/bin/emden bash tests/run_unit.sh ./$(REL)/unit_tests

validation: bin/emden
	PYTHON=$(PYTHON) OMP_WAIT_POLICY=PASSIVE bash tests/validation/run_all.sh

test: bin/emden $(REL)/unit_tests
	$(MAKE) --no-print-directory docs
	$(MAKE) --no-print-directory unit
	$(MAKE) --no-print-directory validation
	$(MAKE) --no-print-directory mpi-test

# The MPI tests (tests/mpi/run_mpi.sh) compare runs on 1, 2 and 4 ranks with the OpenMP
# binary bit for bit; skipped, saying why, where mpicxx is missing (make deps installs it).
ifeq ($(HAVE_MPICXX),1)
mpi-test: $(MPIB)/emden $(MPIB)/mpi_unit_tests bin/emden
	PYTHON=$(PYTHON) OMP_WAIT_POLICY=PASSIVE EMDEN_MPI_BIN=$(CURDIR)/$(MPIB)/emden EMDEN_BIN=$(CURDIR)/bin/emden \
	  EMDEN_MPI_UNIT=$(CURDIR)/$(MPIB)/mpi_unit_tests \
	  bash tests/mpi/run_mpi.sh
else
mpi-test:
	@echo "mpi-test: SKIPPED: $(MPICXX) not found (make deps installs libopenmpi-dev and openmpi-bin)"
endif

# Everything but the CLI and DataSafety tests (they run the release binary) and the whole-run suites that
# take seconds at -O3 and many minutes under the sanitizers (shock tubes, EOS energy runs).
SAN_EXCLUDE := CLI.*:DataSafety.*:SwitchShockTube.*:EosEnergy.*:EnergyBookkeeping.*
sanitize: $(SAN)/unit_tests
	ASAN_OPTIONS=detect_leaks=0 UBSAN_OPTIONS=print_stacktrace=1 OMP_NUM_THREADS=2 \
	  bash tests/run_unit.sh ./$(SAN)/unit_tests --gtest_filter=-$(SAN_EXCLUDE)

demo: bin/emden
	PYTHON=$(PYTHON) bash tests/demo.sh

bench: bin/emden $(REL)/bench_emden $(if $(HAVE_MPICXX),$(MPIB)/emden)
	PYTHON=$(PYTHON) bash bench/run_bench.sh

params-table: bin/emden
	./bin/emden --list-params

# The user manual (docs/, Sphinx with MyST Markdown and the furo theme) into build/docs; any
# warning fails the build.  The parameter reference is generated from the binary's schema
# (bin/emden --list-params) into build/docs-gen, which docs/parameters.md includes.
SPHINX ?= /usr/bin/sphinx-build
docs: bin/emden
	$(PYTHON) docs/gen_params.py ./bin/emden build/docs-gen/parameters.md
	$(SPHINX) -W --keep-going -q -b html docs build/docs
	@echo "docs: build/docs/index.html"

clean:
	rm -rf build bin
