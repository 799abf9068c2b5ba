// The one translation unit with doctest's main. Every other tests/test_<module>.cpp holds the
// tests of one module, in a TEST_SUITE named after it (run one with: build/mtc_tests -ts=core).
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>
