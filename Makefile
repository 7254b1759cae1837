# reactd -- build, tests and tools.  `make` builds, `make test` runs everything.
CC      ?= cc
OPT     ?= -O2
CFLAGS  ?= $(OPT) -g
CFLAGS  += -std=c11 -D_POSIX_C_SOURCE=200809L -D_DEFAULT_SOURCE -mavx2 -mfma \
           -Wall -Wextra -Werror -Wshadow -Wno-unused-function -fPIC \
           -Imodel -Iproto -I/usr/include/x86_64-linux-gnu
LDLIBS  += -lcjson -lnettle -lopenblas -lpng -lm -lpthread
B       ?= build

LIB_SRC   := $(wildcard model/*.c)
PROTO_SRC := $(wildcard proto/*.c)
LIB_OBJ   := $(LIB_SRC:%.c=$(B)/%.o) $(PROTO_SRC:%.c=$(B)/%.o)
TOOL_SRC  := $(wildcard model/tool/*.c)
TEST_SRC  := $(wildcard tests/unit/test_*.c)
TESTS     := $(TEST_SRC:tests/unit/%.c=$(B)/tests/%)
HDRS      := $(wildcard model/*.h proto/*.h model/tool/*.h server/*.h tests/unit/*.h)

SERVER_SRC := $(wildcard server/*.c)
SERVER     := $(if $(SERVER_SRC),$(B)/reactd)

all: $(B)/libreact.a $(B)/libreact.so $(B)/reactgan $(SERVER) $(TESTS)

$(B)/%.o: %.c $(HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -c $< -o $@

$(B)/libreact.a: $(LIB_OBJ)
	@rm -f $@
	ar rcs $@ $^

$(B)/libreact.so: $(LIB_OBJ)
	$(CC) -shared -o $@ $^ $(LDFLAGS) $(LDLIBS)

$(B)/reactgan: $(TOOL_SRC:%.c=$(B)/%.o) $(B)/libreact.a
	$(CC) $(LDFLAGS) -o $@ $^ $(LDLIBS)

# The daemon: server/*.c over libreact and libmicrohttpd.
$(B)/reactd: $(SERVER_SRC:%.c=$(B)/%.o) $(B)/libreact.a
	$(CC) $(LDFLAGS) -o $@ $^ -lmicrohttpd $(LDLIBS)

$(B)/tests/%: tests/unit/%.c $(B)/libreact.a $(HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -Itests/unit -Iserver -o $@ $< $(B)/libreact.a $(LDFLAGS) $(LDLIBS)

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

clean:
	rm -rf build build-asan build-f64 build-fuzz

.PHONY: all test unit asan f64 clean

# libFuzzer targets: every tests/fuzz/fuzz_NAME.c, built by clang straight
# from the sources (every object instrumented) in build-fuzz/.  `make
# fuzz-run` runs each for FUZZ_TIME seconds from the seeds in
# tests/fuzz/corpus/NAME/; what they learn goes to tests/fuzz/corpus-NAME/.
FUZZ_B    ?= build-fuzz
FUZZ_TIME ?= 60
FUZZ_SRC  := $(wildcard tests/fuzz/fuzz_*.c)
FUZZERS   := $(FUZZ_SRC:tests/fuzz/%.c=$(FUZZ_B)/%)
FUZZ_LIBS := $(LDLIBS) $(if $(wildcard server/*.c),-lmicrohttpd)

fuzz: $(FUZZERS)

$(FUZZ_B)/fuzz_%: tests/fuzz/fuzz_%.c $(LIB_SRC) $(PROTO_SRC) $(HDRS)
	@mkdir -p $(dir $@)
	clang $(CFLAGS) -Iserver -O1 -fno-omit-frame-pointer -fsanitize=fuzzer,address,undefined \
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
# C programs of clients/c/ into $(B)/examples/.
WEB_FILES := $(wildcard clients/web/*.html clients/web/*.js clients/web/*.css)

$(B)/gen/web_assets.c: $(WEB_FILES) clients/web/embed.sh
	@mkdir -p $(dir $@)
	sh clients/web/embed.sh $@ $(WEB_FILES)

$(B)/gen/web_assets.o: $(B)/gen/web_assets.c
	$(CC) $(CFLAGS) -c $< -o $@

$(B)/reactd: $(B)/gen/web_assets.o

EXAMPLES := $(patsubst clients/c/%.c,$(B)/examples/%,$(wildcard clients/c/*.c))
all: $(EXAMPLES)
examples: $(EXAMPLES)

$(B)/examples/%: clients/c/%.c $(B)/libreact.a $(HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -o $@ $< $(B)/libreact.a $(LDFLAGS) $(LDLIBS)

.PHONY: examples

# ---- benchmarks (issue #9; docs/performance.md) -----------------------------
# `make bench`: one JSON line per figure for libreact (tests/bench/bench.c)
# and the daemon (tests/bench/daemon_bench.py: wrk, or a bounded Python client),
# for hh8 at He 60, Ha = Hd 300, Hdisc 64, T = 40.  `make bench-peer`: the
# same figures for the PyTorch peer (tests/bench/peer/bench_peer.py) on the
# same model file.  BENCH_FIGS picks figures, BENCH_DATA the hh data.
BENCH_DIR   := $(B)/bench
BENCH_MODEL := $(BENCH_DIR)/hh8-bench.safetensors
BENCH_DATA  ?= ../shared/data/hh
BENCH_FIGS  ?= peak,flops,offline,stream,batch,threads,train
BENCH_PY    ?= /usr/bin/python3

$(BENCH_DIR)/bench: tests/bench/bench.c $(B)/libreact.a $(HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -o $@ $< $(B)/libreact.a $(LDFLAGS) $(LDLIBS)

$(BENCH_MODEL): $(BENCH_DIR)/bench
	$(BENCH_DIR)/bench --figures none --save-model $@

bench: $(BENCH_DIR)/bench $(BENCH_MODEL) $(SERVER)
	$(BENCH_DIR)/bench --model $(BENCH_MODEL) --data $(BENCH_DATA) --figures $(BENCH_FIGS)
	$(BENCH_PY) tests/bench/daemon_bench.py --reactd $(B)/reactd --model $(BENCH_MODEL)

bench-peer: $(BENCH_DIR)/bench $(BENCH_MODEL)
	$(BENCH_PY) tests/bench/peer/bench_peer.py --model $(BENCH_MODEL) --data $(BENCH_DATA) \
	    --figures $(BENCH_FIGS)

.PHONY: bench bench-peer
