// The doctest runner for every test in the project (registered with ctest per test case).
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>
