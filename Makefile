# reactd -- build, tests and tools.  `make` builds, `make test` runs everything,
# `make install` installs (PREFIX, DESTDIR; docs/architecture.md, "Installing").
CC      ?= cc
OPT     ?= -O2
CFLAGS  ?= $(OPT) -g
# The vector kernels (model/core/kern.h) exist in portable C, AVX2 + FMA and
# AVX-512F; only their files get target flags, everything else is built for
# the architecture's baseline, and the variant is chosen at run time from
# cpuid (REACTD_KERNELS overrides).  `make SIMD=` leaves the variants out
# (the portable kernels only); on a non-x86 machine they are left out anyway.
SIMD    ?= auto
B       ?= build
PKG_CONFIG ?= pkg-config

# The version is model/core/react.h's RG_VERSION_*; the SONAME carries the major.
rg_version_part = $(shell sed -n 's/^\#define RG_VERSION_$(1) \([0-9][0-9]*\)$$/\1/p' model/core/react.h)
MAJOR   := $(call rg_version_part,MAJOR)
VERSION := $(MAJOR).$(call rg_version_part,MINOR).$(call rg_version_part,PATCH)

# rg_real is double in a build with -DRG_DOUBLE: a different ABI, so its
# library has another name (libreact-f64.so.0, libreact-f64.pc) and its .pc
# hands -DRG_DOUBLE to whoever compiles against it.
ifneq ($(findstring -DRG_DOUBLE,$(CFLAGS) $(CPPFLAGS)),)
LIBNAME := react-f64
PC_CFLAGS := -DRG_DOUBLE
else
LIBNAME := react
PC_CFLAGS :=
endif

# Dependencies by their pkg-config names: libreact's (inference: cJSON for
# the model files, OpenBLAS), the codecs' (libreact-proto: cJSON, nettle for
# the WebSocket handshake), the tool's (the attention PNGs), the daemon's.
# libreact-train needs nothing more than libreact.  Without pkg-config, plain
# -l flags.
LIB_PKGS    := libcjson openblas
PROTO_PKGS  := libcjson nettle
TOOL_PKGS   := libpng
SERVER_PKGS := libmicrohttpd
ifeq ($(shell $(PKG_CONFIG) --exists $(LIB_PKGS) $(PROTO_PKGS) $(TOOL_PKGS) && echo yes),yes)
DEP_CFLAGS  := $(shell $(PKG_CONFIG) --cflags $(LIB_PKGS) $(PROTO_PKGS) $(TOOL_PKGS))
LIB_LIBS    := $(shell $(PKG_CONFIG) --libs $(LIB_PKGS)) -lm -lpthread
PROTO_LIBS  := $(shell $(PKG_CONFIG) --libs $(PROTO_PKGS))
TOOL_LIBS   := $(shell $(PKG_CONFIG) --libs $(TOOL_PKGS))
else
$(warning $(PKG_CONFIG) does not know $(LIB_PKGS) $(PROTO_PKGS) $(TOOL_PKGS): using plain -l flags)
DEP_CFLAGS  := -I/usr/include/x86_64-linux-gnu
LIB_LIBS    := -lcjson -lopenblas -lm -lpthread
PROTO_LIBS  := -lcjson -lnettle
TOOL_LIBS   := -lpng
endif
SERVER_CFLAGS := $(shell $(PKG_CONFIG) --cflags $(SERVER_PKGS) 2>/dev/null)
SERVER_LIBS := $(or $(shell $(PKG_CONFIG) --libs $(SERVER_PKGS) 2>/dev/null),-lmicrohttpd)
# What a program over all three libraries links (the tool, the unit tests).
LDLIBS  += $(TOOL_LIBS) $(PROTO_LIBS) $(LIB_LIBS)

# The library's folders (docs/architecture.md): each is an -I directory, so
# that includes stay bare names ("lstm.h").  core, nn and infer are libreact
# (what an embedder links: inference, streaming, model files, the synthetic
# actors); train, data and eval are libreact-train (training, the dataset
# loaders, the metrics), for the tool and the tests.
REACT_DIRS := core nn infer
TRAIN_DIRS := train data eval
MODEL_DIRS := $(REACT_DIRS) $(TRAIN_DIRS)

# -fvisibility=hidden: the shared library exports what model/core/react.h marks
# RG_API and nothing else (tests/install checks the list); static linking
# (the tools, the tests) sees every symbol as before.  -MMD -MP: each object
# depends on the headers it includes, listed in its .d file.
RG_CFLAGS := -std=c11 -D_POSIX_C_SOURCE=200809L -D_DEFAULT_SOURCE \
             -Wall -Wextra -Werror -Wshadow -Wno-unused-function -fPIC -fvisibility=hidden \
             $(addprefix -Imodel/,$(MODEL_DIRS)) -Iproto $(DEP_CFLAGS)
ALL_CFLAGS = $(CFLAGS) $(RG_CFLAGS) $(CPPFLAGS)
DEPFLAGS   = -MMD -MP -MF $(basename $@).d

REACT_SRC := $(foreach d,$(REACT_DIRS),$(wildcard model/$(d)/*.c))
TRAIN_SRC := $(foreach d,$(TRAIN_DIRS),$(wildcard model/$(d)/*.c))
LIB_SRC   := $(REACT_SRC) $(TRAIN_SRC)
PROTO_SRC := $(wildcard proto/*.c)
LIB_OBJ   := $(REACT_SRC:%.c=$(B)/%.o)
TRAIN_OBJ := $(TRAIN_SRC:%.c=$(B)/%.o)
PROTO_OBJ := $(PROTO_SRC:%.c=$(B)/%.o)
TOOL_SRC  := $(wildcard tools/reactgan/*.c)
TEST_SRC  := $(wildcard tests/unit/test_*.c)
TESTS     := $(TEST_SRC:tests/unit/%.c=$(B)/tests/%)
HDRS      := $(foreach d,$(MODEL_DIRS),$(wildcard model/$(d)/*.h)) \
             $(wildcard proto/*.h tools/reactgan/*.h server/*.h tests/unit/*.h)

SERVER_SRC := $(wildcard server/*.c)
SERVER     := $(if $(SERVER_SRC),$(B)/reactd)

LIB_A   := $(B)/lib$(LIBNAME).a
TRAIN_A := $(B)/lib$(LIBNAME)-train.a
PROTO_A := $(B)/lib$(LIBNAME)-proto.a
# Link order: a library before the ones it uses.
ALL_A   := $(TRAIN_A) $(PROTO_A) $(LIB_A)
SONAME  := lib$(LIBNAME).so.$(MAJOR)
LIB_SO  := $(B)/lib$(LIBNAME).so.$(VERSION)
LIB_SOS := $(LIB_SO) $(B)/$(SONAME) $(B)/lib$(LIBNAME).so

all: $(ALL_A) $(LIB_SOS) $(B)/reactgan $(SERVER) $(TESTS)

# An object whose .d is missing (a build dir from before -MMD) is made
# again: the empty rule `%.d: ;` at the end "makes" the missing .d.
$(B)/%.o: %.c $(B)/%.d
	@mkdir -p $(dir $@)
	$(CC) $(ALL_CFLAGS) $(DEPFLAGS) -c $< -o $@

$(B)/server/%.o: ALL_CFLAGS += $(SERVER_CFLAGS)

# The kernel variants' target flags: x86 only, AVX-512 where the compiler
# knows it.  A file compiled without its flags has no table (kern.h).
ifeq ($(SIMD),auto)
ifneq ($(filter x86_64% i686% i386%,$(shell $(CC) -dumpmachine)),)
KERN_AVX2_FLAGS   := -mavx2 -mfma
KERN_AVX512_FLAGS := $(shell $(CC) -mavx512f -mavx2 -mfma -x c -c /dev/null -o /dev/null \
                       2>/dev/null && echo -mavx512f -mavx2 -mfma)
endif
endif
$(B)/model/core/kern_avx2.o: ALL_CFLAGS += $(KERN_AVX2_FLAGS)
$(B)/model/core/kern_avx512.o: ALL_CFLAGS += $(KERN_AVX512_FLAGS)

$(LIB_A): $(LIB_OBJ)
	@rm -f $@
	ar rcs $@ $^

$(TRAIN_A): $(TRAIN_OBJ)
	@rm -f $@
	ar rcs $@ $^

$(PROTO_A): $(PROTO_OBJ)
	@rm -f $@
	ar rcs $@ $^

# The shared library: SONAME lib$(LIBNAME).so.MAJOR, the symbol version node
# of model/libreact.map, and the two links a linker and a loader look for.
$(LIB_SO): $(LIB_OBJ) model/libreact.map
	$(CC) -shared -Wl,-soname,$(SONAME) -Wl,--version-script=model/libreact.map \
	    -o $@ $(LIB_OBJ) $(LDFLAGS) $(LIB_LIBS)

$(B)/$(SONAME): $(LIB_SO)
	ln -sf $(notdir $<) $@

$(B)/lib$(LIBNAME).so: $(B)/$(SONAME)
	ln -sf $(SONAME) $@

$(B)/reactgan: $(TOOL_SRC:%.c=$(B)/%.o) $(ALL_A)
	$(CC) $(LDFLAGS) -o $@ $^ $(LDLIBS)

# The daemon: server/*.c over libreact, the codecs and libmicrohttpd (no
# training, no loaders, no libpng).
$(B)/reactd: $(SERVER_SRC:%.c=$(B)/%.o) $(PROTO_A) $(LIB_A)
	$(CC) $(LDFLAGS) -o $@ $^ $(SERVER_LIBS) $(PROTO_LIBS) $(LIB_LIBS)

$(B)/tests/%: tests/unit/%.c $(ALL_A) $(B)/tests/%.d
	@mkdir -p $(dir $@)
	$(CC) $(ALL_CFLAGS) $(DEPFLAGS) -Itests/unit -Iserver -o $@ $< $(ALL_A) $(LDFLAGS) $(LDLIBS)

# Unit tests in the normal build, the double-precision build, the sanitizer
# build, then the integration tests.  tests/run adds up "N passed, M failed".
test: all
	./tests/run

unit: all
	./tests/run --unit-only $(B)

# AddressSanitizer + UndefinedBehaviorSanitizer build of everything, in build-asan/.
asan:
	$(MAKE) B=build-asan CC=clang OPT="-O1 -fno-omit-frame-pointer -fsanitize=address,undefined -fno-sanitize-recover=all" \
	    LDFLAGS="-fsanitize=address,undefined" all

# The math in double precision, for the gradient checks, in build-f64/.
f64:
	$(MAKE) B=build-f64 OPT="-O2 -DRG_DOUBLE" all

# The portable kernels only (no AVX2 or AVX-512 variant), in build-portable/:
# the build a non-x86 machine gets, checkable on x86.
portable:
	$(MAKE) B=build-portable SIMD= all

# reactgan train over MPI ranks (Debian's openmpi-bin, libopenmpi-dev;
# docs/training.md), in build-mpi/: mpicc, and RG_MPI for tools/reactgan/dist.c.
# The library is the same; only the tool talks to MPI.
mpi:
	$(MAKE) B=build-mpi CC=mpicc OPT="-O2 -DRG_MPI" build-mpi/reactgan

clean:
	rm -rf build build-asan build-f64 build-fuzz build-portable build-mpi

.PHONY: all test unit asan f64 portable mpi clean

# ---- installing -------------------------------------------------------------
# `make install PREFIX=/usr/local DESTDIR=`: the public header, the static and
# shared libraries, the .pc, the two programs and the shipped models.
# `make uninstall` with the same variables removes exactly those.
PREFIX     ?= /usr/local
BINDIR     ?= $(PREFIX)/bin
LIBDIR     ?= $(PREFIX)/lib
INCLUDEDIR ?= $(PREFIX)/include
DATADIR    ?= $(PREFIX)/share
PC_DIR     := $(LIBDIR)/pkgconfig
MODEL_DIR  := $(DATADIR)/reactd/models
MODELS     := $(wildcard model/weights/*.safetensors model/weights/*.log)
PROGRAMS   := $(B)/reactgan $(SERVER)

# The .pc names PREFIX, so install writes it anew each time.
install: $(LIB_A) $(LIB_SOS) $(PROGRAMS) model/libreact.pc.in
	sed -e 's|@PREFIX@|$(PREFIX)|' -e 's|@LIBDIR@|$(LIBDIR)|' -e 's|@INCLUDEDIR@|$(INCLUDEDIR)|' \
	    -e 's|@VERSION@|$(VERSION)|' -e 's|@LIBNAME@|$(LIBNAME)|' -e 's|@CFLAGS@|$(PC_CFLAGS)|' \
	    -e 's|@REQUIRES@|$(LIB_PKGS)|' model/libreact.pc.in > $(B)/lib$(LIBNAME).pc
	install -d $(DESTDIR)$(BINDIR) $(DESTDIR)$(LIBDIR) $(DESTDIR)$(PC_DIR) \
	    $(DESTDIR)$(INCLUDEDIR)/libreact $(DESTDIR)$(MODEL_DIR)
	install -m 644 model/core/react.h $(DESTDIR)$(INCLUDEDIR)/libreact/react.h
	install -m 644 $(LIB_A) $(DESTDIR)$(LIBDIR)/
	install -m 755 $(LIB_SO) $(DESTDIR)$(LIBDIR)/
	ln -sf $(notdir $(LIB_SO)) $(DESTDIR)$(LIBDIR)/$(SONAME)
	ln -sf $(SONAME) $(DESTDIR)$(LIBDIR)/lib$(LIBNAME).so
	install -m 644 $(B)/lib$(LIBNAME).pc $(DESTDIR)$(PC_DIR)/
	install -m 755 $(PROGRAMS) $(DESTDIR)$(BINDIR)/
	$(if $(MODELS),install -m 644 $(MODELS) $(DESTDIR)$(MODEL_DIR)/)

# Only what install put there; the directories of this project go too when
# they are left empty, the standard ones (bin, lib, ...) stay.
uninstall:
	rm -f $(DESTDIR)$(INCLUDEDIR)/libreact/react.h $(DESTDIR)$(LIBDIR)/lib$(LIBNAME).a \
	    $(DESTDIR)$(LIBDIR)/$(notdir $(LIB_SO)) $(DESTDIR)$(LIBDIR)/$(SONAME) \
	    $(DESTDIR)$(LIBDIR)/lib$(LIBNAME).so $(DESTDIR)$(PC_DIR)/lib$(LIBNAME).pc \
	    $(addprefix $(DESTDIR)$(BINDIR)/,$(notdir $(PROGRAMS))) \
	    $(addprefix $(DESTDIR)$(MODEL_DIR)/,$(notdir $(MODELS)))
	-rmdir $(DESTDIR)$(INCLUDEDIR)/libreact $(DESTDIR)$(MODEL_DIR) $(DESTDIR)$(DATADIR)/reactd 2>/dev/null

# tests/install/run.sh: install into a temporary prefix, build the embedding
# example with pkg-config against it, check the exported symbols, uninstall.
test-install: all
	tests/install/run.sh $(B)

.PHONY: install uninstall test-install

# libFuzzer targets: every tests/fuzz/fuzz_NAME.c, built by clang straight
# from the sources (every object instrumented) in build-fuzz/.  `make
# fuzz-run` runs each for FUZZ_TIME seconds from the seeds in
# tests/fuzz/corpus/NAME/; what they learn goes to tests/fuzz/corpus-NAME/.
FUZZ_B    ?= build-fuzz
FUZZ_TIME ?= 60
FUZZ_SRC  := $(wildcard tests/fuzz/fuzz_*.c)
FUZZERS   := $(FUZZ_SRC:tests/fuzz/%.c=$(FUZZ_B)/%)
FUZZ_LIBS := $(if $(wildcard server/*.c),$(SERVER_LIBS)) $(LDLIBS)

fuzz: $(FUZZERS)

$(FUZZ_B)/fuzz_%: tests/fuzz/fuzz_%.c $(LIB_SRC) $(PROTO_SRC) $(HDRS)
	@mkdir -p $(dir $@)
	clang $(ALL_CFLAGS) $(SERVER_CFLAGS) -Iserver -O1 -fno-omit-frame-pointer -fsanitize=fuzzer,address,undefined \
	    -fno-sanitize-recover=all -o $@ $< $(LIB_SRC) $(PROTO_SRC) $(FUZZ_LIBS)

fuzz-run: $(FUZZERS)
	@for f in $(FUZZERS); do n=$${f##*/fuzz_}; mkdir -p tests/fuzz/corpus-$$n; \
	    echo "fuzz: $$n for $(FUZZ_TIME) s"; \
	    $$f -max_total_time=$(FUZZ_TIME) -max_len=65536 -print_final_stats=0 \
	        tests/fuzz/corpus-$$n tests/fuzz/corpus/$$n 2>&1 | tail -2 || exit 1; done

fuzz-model: $(FUZZ_B)/fuzz_model
	@mkdir -p tests/fuzz/corpus-model
	$(FUZZ_B)/fuzz_model -max_total_time=$(FUZZ_TIME) -max_len=65536 \
	    tests/fuzz/corpus-model tests/fuzz/corpus/model

.PHONY: fuzz fuzz-run fuzz-model

# ---- clients (clients/): the web viewer compiled into reactd, the C examples.
# clients/web/embed.sh turns the viewer's files into C arrays that
# server/routes_web.c serves at / and /web/NAME.  `make examples` builds the
# C programs of clients/c/ into $(B)/examples/.  proto/openapi.yaml rides
# along, served at /openapi.yaml: the document the daemon was built with.
WEB_FILES := $(wildcard clients/web/*.html clients/web/*.js clients/web/*.css) proto/openapi.yaml

$(B)/gen/web_assets.c: $(WEB_FILES) clients/web/embed.sh
	@mkdir -p $(dir $@)
	sh clients/web/embed.sh $@ $(WEB_FILES)

$(B)/gen/web_assets.o: $(B)/gen/web_assets.c
	$(CC) $(ALL_CFLAGS) -c $< -o $@

$(B)/reactd: $(B)/gen/web_assets.o

EXAMPLES := $(patsubst clients/c/%.c,$(B)/examples/%,$(wildcard clients/c/*.c))
all: $(EXAMPLES)
examples: $(EXAMPLES)

$(B)/examples/%: clients/c/%.c $(PROTO_A) $(LIB_A) $(B)/examples/%.d
	@mkdir -p $(dir $@)
	$(CC) $(ALL_CFLAGS) $(DEPFLAGS) -o $@ $< $(PROTO_A) $(LIB_A) $(LDFLAGS) $(PROTO_LIBS) $(LIB_LIBS)

.PHONY: examples

# ---- benchmarks (issue #9; docs/performance.md) -----------------------------
# `make bench`: one JSON line per figure for libreact (tests/bench/bench.c)
# and the daemon (tests/bench/daemon_bench.py: wrk, or a bounded Python client),
# for hh8 at He 60, Ha = Hd 300, Hdisc 64, T = 40.  `make bench-peer`: the
# same figures for the PyTorch peer (tests/bench/peer/bench_peer.py) on the
# same model file, and ONNX Runtime's (offline, batch) beside them.  BENCH_FIGS picks figures, BENCH_DATA the hh data.
BENCH_DIR   := $(B)/bench
BENCH_MODEL := $(BENCH_DIR)/hh8-bench.safetensors
BENCH_DATA  ?= ../shared/data/hh
BENCH_FIGS  ?= peak,flops,offline,stream,batch,threads,train
BENCH_PY    ?= /usr/bin/python3

$(BENCH_DIR)/bench: tests/bench/bench.c $(ALL_A) $(BENCH_DIR)/bench.d
	@mkdir -p $(dir $@)
	$(CC) $(ALL_CFLAGS) $(DEPFLAGS) -o $@ $< $(ALL_A) $(LDFLAGS) $(LDLIBS)

$(BENCH_MODEL): $(BENCH_DIR)/bench
	$(BENCH_DIR)/bench --figures none --save-model $@

bench: $(BENCH_DIR)/bench $(BENCH_MODEL) $(SERVER)
	$(BENCH_DIR)/bench --model $(BENCH_MODEL) --data $(BENCH_DATA) --figures $(BENCH_FIGS)
	$(BENCH_PY) tests/bench/daemon_bench.py --reactd $(B)/reactd --model $(BENCH_MODEL)

# The ONNX Runtime peer: the same model exported by tests/ref/export_onnx.py
# (T = 40, opset 13), run by npm's onnxruntime-node (tests/bench/onnx/, pinned
# by its package-lock.json; --ignore-scripts: its install script only fetches
# GPU binaries, the CPU build ships in the package).
ORT_DIR     := tests/bench/onnx
ORT_STAMP   := $(ORT_DIR)/node_modules/onnxruntime-node/package.json
BENCH_ONNX  := $(BENCH_DIR)/hh8-bench.onnx

$(ORT_STAMP): $(ORT_DIR)/package.json $(ORT_DIR)/package-lock.json
	cd $(ORT_DIR) && npm ci --ignore-scripts --no-audit --no-fund --loglevel=error
	@touch $@

$(BENCH_ONNX): $(BENCH_MODEL) tests/ref/export_onnx.py tests/ref/reactgan_ref.py
	$(BENCH_PY) tests/ref/export_onnx.py --model $(BENCH_MODEL) --out $@

onnx-peer: $(ORT_STAMP)

bench-peer: $(BENCH_DIR)/bench $(BENCH_MODEL) $(BENCH_ONNX) $(ORT_STAMP)
	$(BENCH_PY) tests/bench/peer/bench_peer.py --model $(BENCH_MODEL) --data $(BENCH_DATA) \
	    --figures $(BENCH_FIGS) --onnx $(BENCH_ONNX)

.PHONY: bench bench-peer onnx-peer

# The header dependencies -MMD wrote (none before the first build).
-include $(wildcard $(B)/model/*/*.d $(B)/tools/reactgan/*.d $(B)/proto/*.d $(B)/server/*.d \
                    $(B)/tests/*.d $(B)/examples/*.d $(B)/bench/*.d)
%.d: ;
.PRECIOUS: %.d
