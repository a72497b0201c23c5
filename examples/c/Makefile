# The example C codec shim: make -C examples/c  ->  examples/c/build/codec_shim
BUILD ?= build
CFLAGS ?= -std=c11 -O2 -Wall -Wextra -Werror -D_POSIX_C_SOURCE=200809L

$(BUILD)/codec_shim: codec_shim.c
	mkdir -p $(BUILD)
	$(CC) $(CFLAGS) -o $@ $< -lcjson -lm

clean:
	rm -rf $(BUILD)
.PHONY: clean
