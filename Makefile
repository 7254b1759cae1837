# reactd -- build, tests and tools.  `make` builds, `make test` runs everything.
CC      ?= cc
OPT     ?= -O2
CFLAGS  ?= $(OPT) -g
CFLAGS  += -std=c11 -D_POSIX_C_SOURCE=200809L -D_DEFAULT_SOURCE -mavx2 -mfma \
           -Wall -Wextra -Werror -Wshadow -Wno-unused-function -fPIC \
           -Imodel -Iproto -I/usr/include/x86_64-linux-gnu
LDLIBS  += -lcjson -lopenblas -lpng -lm -lpthread
B       ?= build

LIB_SRC   := $(wildcard model/*.c)
PROTO_SRC := $(wildcard proto/*.c)
LIB_OBJ   := $(LIB_SRC:%.c=$(B)/%.o) $(PROTO_SRC:%.c=$(B)/%.o)
TOOL_SRC  := $(wildcard model/tool/*.c)
TEST_SRC  := $(wildcard tests/unit/test_*.c)
TESTS     := $(TEST_SRC:tests/unit/%.c=$(B)/tests/%)
HDRS      := $(wildcard model/*.h proto/*.h model/tool/*.h tests/unit/*.h)

all: $(B)/libreact.a $(B)/libreact.so $(B)/reactgan $(TESTS)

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

$(B)/tests/%: tests/unit/%.c $(B)/libreact.a $(HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -Itests/unit -o $@ $< $(B)/libreact.a $(LDFLAGS) $(LDLIBS)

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
	rm -rf build build-asan build-f64

.PHONY: all test unit asan f64 clean

# libFuzzer target for the model loader, built by clang straight from the
# library sources (every object instrumented), in build-fuzz/.  `make
# fuzz-model` runs it for FUZZ_TIME seconds from the seeds in
# tests/fuzz/corpus/model/; what it learns goes to tests/fuzz/corpus-model/.
FUZZ_B    ?= build-fuzz
FUZZ_TIME ?= 60

fuzz: $(FUZZ_B)/fuzz_model

$(FUZZ_B)/fuzz_model: tests/fuzz/fuzz_model.c $(LIB_SRC) $(PROTO_SRC) $(HDRS)
	@mkdir -p $(dir $@)
	clang $(CFLAGS) -O1 -fno-omit-frame-pointer -fsanitize=fuzzer,address,undefined \
	    -fno-sanitize-recover=all -o $@ tests/fuzz/fuzz_model.c $(LIB_SRC) $(PROTO_SRC) $(LDLIBS)

fuzz-model: $(FUZZ_B)/fuzz_model
	@mkdir -p tests/fuzz/corpus-model
	$(FUZZ_B)/fuzz_model -max_total_time=$(FUZZ_TIME) -max_len=65536 \
	    tests/fuzz/corpus-model tests/fuzz/corpus/model

.PHONY: fuzz fuzz-model
