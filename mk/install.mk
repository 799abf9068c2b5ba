# mk/install.mk — make install / make uninstall, and the size report of EMBED=1 builds.
#
#   make install [PREFIX=/usr/local] [DESTDIR=...]   installs
#       $(PREFIX)/bin/mtc                      the CLI ($(BUILD)/mtc, built first)
#       $(PREFIX)/lib/libmtc.a                 the embedding library
#       $(PREFIX)/include/mtc.h                its C API
#       $(PREFIX)/share/mtc/models/            the nets mtc capture loads and body.mtcmodel
#       $(PREFIX)/lib/pkgconfig/mtc.pc         pkg-config: cflags and libs for libmtc.a
#   make uninstall [PREFIX=...]                removes exactly those files (and the folders
#                                              share/mtc/models, share/mtc when left empty)
# The model files are copied as they are in models/ (`make models` makes them; install does not
# convert). The installed mtc finds its models without flags: it looks in ../share/mtc/models next to its
# own folder (src/app/cmd_capture.cpp) when ./models has none.
#   make test-install                          the same install into a temporary prefix, checked (make test runs it)
#   make size EMBED=1 [NETS=lite]              `size` of build-embed/mtc (text, data, bss) and the
#                                              bytes of the weights linked in
# NETS=lite (EMBED=1, own build dir build-embed-lite/): the smallest footprint, the detector and
# blazepose-lite only (run it with mtc capture --body-net lite --no-hands --no-face).
ifeq ($(NETS),lite)
NN_EMBED_NETS := blazepose-detector-holistic blazepose-lite
endif
PREFIX ?= /usr/local
DESTDIR ?=
INSTALL_NETS := $(CAPTURE_NETS)
INSTALL_MODELS := $(INSTALL_NETS:%=models/%.mtcnet) models/body.mtcmodel
I_BIN := $(DESTDIR)$(PREFIX)/bin
I_LIB := $(DESTDIR)$(PREFIX)/lib
I_INC := $(DESTDIR)$(PREFIX)/include
I_SHARE := $(DESTDIR)$(PREFIX)/share/mtc/models
I_PC := $(DESTDIR)$(PREFIX)/lib/pkgconfig

.PHONY: install uninstall size
install: $(MTC) $(LIB)
	@for f in $(INSTALL_MODELS); do [ -f $$f ] || { echo "install: $$f is missing: run make models first"; exit 1; }; done
	install -d $(I_BIN) $(I_LIB) $(I_INC) $(I_SHARE) $(I_PC)
	install -m 755 $(MTC) $(I_BIN)/mtc
	install -m 644 $(LIB) $(I_LIB)/libmtc.a
	install -m 644 include/mtc.h $(I_INC)/mtc.h
	install -m 644 $(INSTALL_MODELS) $(I_SHARE)/
	@{ echo 'prefix=$(PREFIX)'; echo 'libdir=$${prefix}/lib'; echo 'includedir=$${prefix}/include'; echo; \
	   echo 'Name: mtc'; echo 'Description: monocular total capture: image or video to 3D body, hands, face'; \
	   echo 'Version: 0'; echo 'Cflags: -I$${includedir}'; \
	   echo 'Libs: -L$${libdir} -lmtc -pthread'; echo 'Libs.private: -lstdc++ -lm'; } > $(I_PC)/mtc.pc
	@echo "install: mtc, libmtc.a, mtc.h, $(words $(INSTALL_MODELS)) model files, mtc.pc under $(DESTDIR)$(PREFIX)"

uninstall:
	rm -f $(I_BIN)/mtc $(I_LIB)/libmtc.a $(I_INC)/mtc.h $(I_PC)/mtc.pc
	rm -f $(addprefix $(I_SHARE)/,$(notdir $(INSTALL_MODELS)))
	-rmdir $(I_SHARE) $(DESTDIR)$(PREFIX)/share/mtc 2>/dev/null || true

# Sizes of the embed build: `size` (Berkeley format) of mtc, and of its weights alone (the
# objects of $(BUILD)/embed/, whose .rodata is the .mtcnet / .mtcmodel bytes).
size: $(MTC)
	@echo "size of $(MTC) ($(if $(filter 1,$(EMBED)),weights linked in: $(NN_EMBED_NETS) body.mtcmodel,no weights linked in))"
	@size $(MTC)
	@if [ -n "$(filter 1,$(EMBED))" ]; then \
	  w=$$(size -t $(filter $(BUILD)/obj/$(BUILD)/embed/%,$(EXTRA_MTC_OBJ)) | awk 'END {print $$1 + $$2}'); \
	  t=$$(size $(MTC) | awk 'NR == 2 {print $$1 + $$2}'); \
	  echo "weights: $$w bytes; code and other data: $$((t - w)) bytes"; fi

# `make test` runs the install check (tools/install_check.sh: install into a temporary prefix,
# capture from another folder without --models, build the C example through pkg-config,
# uninstall; a few seconds of CPU).
TEST_PREREQS += test-install
.PHONY: test-install
test-install: $(MTC) $(LIB) $(CAPTURE_MODELS)
	bash tools/install_check.sh
