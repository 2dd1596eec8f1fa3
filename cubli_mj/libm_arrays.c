/* libm's functions over arrays, for the elementwise control laws of a fleet (cubli_mj/elementwise.py).
 *
 * A single run's law calls Python's math.sin etc., which call these same libm functions one value at a time; a
 * fleet's law calls them here on every run's value in one loop, so both give the same bits (numpy's own sin and
 * arcsin differ from libm's in the last bit). Compiled without -ffast-math so that the compiler keeps the calls
 * to libm instead of a vectorised approximation. Each returns how many finite values were outside the function's
 * domain (asin of 2: NaN, as C gives it), so that the Python side can raise the ValueError the math module raises
 * without a second pass over the results.
 */
#include <math.h>

#define EACH(name, f)                                               \
  long each_##name(const double* x, double* y, long n) {           \
    long outside = 0;                                               \
    for (long i = 0; i < n; i++) {                                  \
      y[i] = f(x[i]);                                               \
      outside += isnan(y[i]) && isfinite(x[i]);                     \
    }                                                               \
    return outside;                                                 \
  }

EACH(sin, sin)
EACH(cos, cos)
EACH(asin, asin)
EACH(acos, acos)

/* sin and cos of every value in one pass (the laws need both of most angles): two libm calls per value, not
 * glibc's sincos, so that the bits are those of math.sin and math.cos. */
void each_sincos(const double* x, double* s, double* c, long n) {
  for (long i = 0; i < n; i++) {
    s[i] = sin(x[i]);
    c[i] = cos(x[i]);
  }
}

void each_atan2(const double* y, const double* x, double* out, long n) {
  for (long i = 0; i < n; i++) out[i] = atan2(y[i], x[i]);
}
