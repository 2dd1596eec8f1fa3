/* libm's functions over arrays, for the elementwise control laws of a fleet (cubli_mj/elementwise.py).
 *
 * A single run's law calls Python's math.sin etc., which call these same libm functions one value at a time; a
 * fleet's law calls them here on every run's value in one loop, so both give the same bits (numpy's own sin and
 * arcsin differ from libm's in the last bit). Compiled without -ffast-math so that the compiler keeps the calls
 * to libm instead of a vectorised approximation. A domain error (asin of 2) gives NaN, as C does; the Python side
 * turns it into the ValueError the math module raises.
 */
#include <math.h>

#define EACH(name, f)                                               \
  void each_##name(const double* x, double* y, long n) {           \
    for (long i = 0; i < n; i++) y[i] = f(x[i]);                    \
  }

EACH(sin, sin)
EACH(cos, cos)
EACH(asin, asin)
EACH(acos, acos)

void each_atan2(const double* y, const double* x, double* out, long n) {
  for (long i = 0; i < n; i++) out[i] = atan2(y[i], x[i]);
}
