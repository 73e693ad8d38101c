# The saa-hil board library (C99, no heap, no OS) and its tests.
#   make test      unit tests against the Rust golden packets (tests/golden.txt)
#   make sanitize  the same and the decoder fuzz under AddressSanitizer + UBSan
#   make size      code and data size of the library for the host (and Cortex-M4 if arm-none-eabi-gcc is installed)
CC ?= cc
CFLAGS ?= -std=c99 -O2 -Wall -Wextra -Wpedantic -Werror -Wshadow -Wconversion -Wno-sign-conversion
SRC := src/packets.c src/serial.c src/can.c src/slcan.c src/session.c
OUT ?= build

.PHONY: test sanitize fuzz size clean board
test: $(OUT)/test_board
	$(OUT)/test_board tests/golden.txt

# The example board (examples/): the library + an attitude/altitude hold on a pty or serial line.
board: $(OUT)/saa-board-c
$(OUT)/saa-board-c: $(SRC) examples/board.c examples/hold.c examples/hold.h include/saa_hil/*.h
	@mkdir -p $(OUT)
	$(CC) $(CFLAGS) -Wno-conversion -Iinclude -Iexamples $(SRC) examples/board.c examples/hold.c -lm -o $@

$(OUT)/test_board: $(SRC) tests/test_board.c include/saa_hil/*.h
	@mkdir -p $(OUT)
	$(CC) $(CFLAGS) -Iinclude $(SRC) tests/test_board.c -o $@

$(OUT)/fuzz_decoders: $(SRC) tests/fuzz_decoders.c include/saa_hil/*.h
	@mkdir -p $(OUT)
	$(CC) $(CFLAGS) -Iinclude $(SRC) tests/fuzz_decoders.c -o $@

SAN := -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -g
sanitize:
	@mkdir -p $(OUT)/san
	$(CC) $(CFLAGS) $(SAN) -Iinclude $(SRC) tests/test_board.c -o $(OUT)/san/test_board
	$(CC) $(CFLAGS) $(SAN) -Iinclude $(SRC) tests/fuzz_decoders.c -o $(OUT)/san/fuzz_decoders
	$(OUT)/san/test_board tests/golden.txt
	$(OUT)/san/fuzz_decoders 200000 tests/golden.txt

fuzz: $(OUT)/fuzz_decoders
	$(OUT)/fuzz_decoders 1000000 tests/golden.txt

size:
	@mkdir -p $(OUT)/size
	@for f in $(SRC); do $(CC) -std=c99 -Os -Iinclude -c $$f -o $(OUT)/size/host-$$(basename $$f .c).o; done
	size $(OUT)/size/host-*.o
	@if command -v arm-none-eabi-gcc >/dev/null; then \
	  for f in $(SRC); do arm-none-eabi-gcc -std=c99 -Os -mcpu=cortex-m4 -mthumb -Iinclude -c $$f -o $(OUT)/size/m4-$$(basename $$f .c).o; done; \
	  arm-none-eabi-size -t $(OUT)/size/m4-*.o; fi

clean:
	rm -rf $(OUT)
