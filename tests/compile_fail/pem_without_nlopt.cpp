// Compile-fail test: a target that includes ident/pem.hpp without linking magctl::nlopt gets
// an #error that names the target, not "undefined reference to nlopt_create" at link time.
// Without MAGCTL_COMPILE_FAIL it is compiled as the tests are, with magctl::nlopt.
// expect-error: link the CMake target magctl::nlopt
#ifdef MAGCTL_COMPILE_FAIL
#undef MAGCTL_HAS_NLOPT
#endif
#include "magctl/ident/pem.hpp"
