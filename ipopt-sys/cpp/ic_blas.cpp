// The level-1 BLAS that Ipopt's vector operations call (IpBlas.cpp: ddot,
// dasum, idamax, daxpy, dcopy, dscal), defined here so that Ipopt links
// these instead of OpenBLAS's.
//
// OpenBLAS picks its kernels by CPU when it starts, and its kernels sum in
// an order of their own (blocks of 16 with fused multiply-adds, then a
// tail), so the same solve took different paths on different CPUs (issue
// 29), and on one CPU its last bits depended on what the thread had solved
// before (issue 32: one case of the 120-solve grid differed between
// --jobs 1 and 2). These loops fix their order of operations by position
// alone, with separate multiplies and adds (the crate compiles for the
// x86-64 baseline, without FMA and without fast math): a solve's vector
// arithmetic is then the same on every machine and in every thread. The
// sums keep four partial sums (entries i mod 4), added as (s0 + s1) +
// (s2 + s3), then the tail: the same result wherever the vector lies, at
// the speed of independent additions rather than one chain.
//
// Fortran's conventions: arguments by reference, 1-based idamax, and a
// negative increment walks the vector from its far end.
#include <cmath>

namespace {

inline long Start(int n, int inc) {
    return inc < 0 ? static_cast<long>(1 - n) * inc : 0;
}

}  // namespace

extern "C" {

// Referenced from ic_ipopt.cpp, so that the linker loads this file (and its
// definitions, before OpenBLAS's) whenever it loads the C interface.
int ic_blas_linked = 1;

double ddot_(const int* n, const double* x, const int* incx, const double* y, const int* incy) {
    if (*n <= 0) return 0.0;
    if (*incx == 1 && *incy == 1) {
        double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
        const int blocks = *n / 4 * 4;
        for (int i = 0; i < blocks; i += 4) {
            s0 += x[i] * y[i];
            s1 += x[i + 1] * y[i + 1];
            s2 += x[i + 2] * y[i + 2];
            s3 += x[i + 3] * y[i + 3];
        }
        double sum = (s0 + s1) + (s2 + s3);
        for (int i = blocks; i < *n; ++i) sum += x[i] * y[i];
        return sum;
    }
    double sum = 0.0;
    long ix = Start(*n, *incx), iy = Start(*n, *incy);
    for (int i = 0; i < *n; ++i, ix += *incx, iy += *incy) sum += x[ix] * y[iy];
    return sum;
}

double dasum_(const int* n, const double* x, const int* incx) {
    if (*n <= 0 || *incx <= 0) return 0.0;
    if (*incx == 1) {
        double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
        const int blocks = *n / 4 * 4;
        for (int i = 0; i < blocks; i += 4) {
            s0 += std::fabs(x[i]);
            s1 += std::fabs(x[i + 1]);
            s2 += std::fabs(x[i + 2]);
            s3 += std::fabs(x[i + 3]);
        }
        double sum = (s0 + s1) + (s2 + s3);
        for (int i = blocks; i < *n; ++i) sum += std::fabs(x[i]);
        return sum;
    }
    double sum = 0.0;
    long ix = 0;
    for (int i = 0; i < *n; ++i, ix += *incx) sum += std::fabs(x[ix]);
    return sum;
}

int idamax_(const int* n, const double* x, const int* incx) {
    if (*n < 1 || *incx <= 0) return 0;
    int best = 1;
    double largest = std::fabs(x[0]);
    long ix = *incx;
    for (int i = 2; i <= *n; ++i, ix += *incx) {
        const double v = std::fabs(x[ix]);
        if (v > largest) {
            largest = v;
            best = i;
        }
    }
    return best;
}

void daxpy_(const int* n, const double* alpha, const double* x, const int* incx, double* y, const int* incy) {
    if (*n <= 0 || *alpha == 0.0) return;
    long ix = Start(*n, *incx), iy = Start(*n, *incy);
    for (int i = 0; i < *n; ++i, ix += *incx, iy += *incy) y[iy] += *alpha * x[ix];
}

void dcopy_(const int* n, const double* x, const int* incx, double* y, const int* incy) {
    if (*n <= 0) return;
    long ix = Start(*n, *incx), iy = Start(*n, *incy);
    for (int i = 0; i < *n; ++i, ix += *incx, iy += *incy) y[iy] = x[ix];
}

void dscal_(const int* n, const double* alpha, double* x, const int* incx) {
    if (*n <= 0 || *incx <= 0) return;
    long ix = 0;
    for (int i = 0; i < *n; ++i, ix += *incx) x[ix] *= *alpha;
}

}  // extern "C"
