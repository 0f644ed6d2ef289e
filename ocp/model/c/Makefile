# headscan C library: static and shared library from the generated sources, and an example.
#
#   make                      libheadscan.a, libheadscan.so and ./example
#   make CC=clang             another compiler
#   make CFLAGS="-O1 -g -fsanitize=address,undefined" LDFLAGS="-fsanitize=address,undefined"
#   make clean
#
# CFLAGS (default -O2) replaces only the optimisation and debugging flags: the language and
# warning flags below are always used, so every build is warning-free or fails. No dependency
# beyond libm. headscan_ocp.c (CasADi output for the optimiser) is not part of the library.

CFLAGS ?= -O2
STRICT = -std=c99 -Wall -Wextra -Werror -pedantic
LDLIBS = -lm

LIB_SRC = headscan.c headscan_model.c
LIB_OBJ = $(LIB_SRC:.c=.o)
PIC_OBJ = $(LIB_SRC:.c=.pic.o)
HEADERS = headscan.h headscan_clearance.h headscan_joints.h headscan_ratings.h headscan_samples.h \
          headscan_model.h

.PHONY: all clean

all: libheadscan.a libheadscan.so example

%.o: %.c $(HEADERS)
	$(CC) $(STRICT) $(CFLAGS) $(CPPFLAGS) -c $< -o $@

%.pic.o: %.c $(HEADERS)
	$(CC) $(STRICT) $(CFLAGS) $(CPPFLAGS) -fPIC -c $< -o $@

libheadscan.a: $(LIB_OBJ)
	rm -f $@
	$(AR) rcs $@ $(LIB_OBJ)

libheadscan.so: $(PIC_OBJ)
	$(CC) $(CFLAGS) $(LDFLAGS) -shared -o $@ $(PIC_OBJ) $(LDLIBS)

example.o: example.c example_data.h headscan.h
	$(CC) $(STRICT) $(CFLAGS) $(CPPFLAGS) -c example.c -o $@

example: example.o libheadscan.a
	$(CC) $(CFLAGS) $(LDFLAGS) -o $@ example.o libheadscan.a $(LDLIBS)

clean:
	rm -f $(LIB_OBJ) $(PIC_OBJ) example.o libheadscan.a libheadscan.so example
