/* Batch-1 latency of glider's emitted x86 code: builds with the emitted files
 * (bench/x86/run.sh) and prints one JSON line like torch_policy.py and ort_policy.js.
 *
 *   glider_latency IMAGE.u8 INSTRUCTION WARMUP RUNS [LOGITS.json]
 *
 * IMAGE.u8 is the raw HWC image the policy reads; the threads are OpenMP's
 * (OMP_NUM_THREADS) when the code was built with -fopenmp. */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "policy.h"

#ifdef _OPENMP
#include <omp.h>
#endif

static double now_ms(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec * 1e3 + t.tv_nsec * 1e-6;
}

static int by_value(const void *a, const void *b) {
  const double x = *(const double *)a, y = *(const double *)b;
  return x < y ? -1 : x > y;
}

#ifdef POLICY_QUANTIZED
typedef int32_t logit_t;
#else
typedef float logit_t;
#endif

int main(int argc, char **argv) {
  static uint8_t image[POLICY_IMAGE_BYTES];
  logit_t logits[POLICY_NUM_ACTIONS];
  FILE *f;
  int instruction, warmup, runs, i, threads = 1;
  double *ms;
  if (argc < 5) {
    fprintf(stderr, "usage: %s IMAGE.u8 INSTRUCTION WARMUP RUNS [LOGITS.json]\n", argv[0]);
    return 2;
  }
  instruction = atoi(argv[2]);
  warmup = atoi(argv[3]);
  runs = atoi(argv[4]);
  if ((f = fopen(argv[1], "rb")) == NULL || fread(image, 1, sizeof image, f) != sizeof image || fgetc(f) != EOF) {
    fprintf(stderr, "%s: not a %d x %d x %d u8 image\n", argv[1], POLICY_IMAGE_HEIGHT, POLICY_IMAGE_WIDTH,
            POLICY_IMAGE_CHANNELS);
    return 2;
  }
  fclose(f);
  if (runs < 1 || warmup < 0 || policy_init() != 0) {
    fprintf(stderr, "bad run counts, or policy_init failed (weights file?)\n");
    return 2;
  }
  if (policy_run(image, instruction, logits) < 0) {
    fprintf(stderr, "policy_run rejected instruction %d\n", instruction);
    return 2;
  }
  if (argc > 5) {
    if ((f = fopen(argv[5], "w")) == NULL) return 2;
    fprintf(f, "{\"logits\": [");
    for (i = 0; i < POLICY_NUM_ACTIONS; ++i) fprintf(f, "%s%.9g", i ? ", " : "", (double)logits[i]);
    fprintf(f, "]}\n");
    fclose(f);
  }
  for (i = 0; i < warmup; ++i) policy_run(image, instruction, logits);
  ms = malloc(sizeof(double) * (size_t)runs);
  for (i = 0; i < runs; ++i) {
    const double t0 = now_ms();
    policy_run(image, instruction, logits);
    ms[i] = now_ms() - t0;
  }
  qsort(ms, (size_t)runs, sizeof(double), by_value);
#ifdef _OPENMP
  threads = omp_get_max_threads();
#endif
  printf("{\"runtime\": \"glider\", \"threads\": %d, \"median_ms\": %.6f, \"p10_ms\": %.6f, \"p90_ms\": %.6f, "
         "\"min_ms\": %.6f, \"runs\": %d}\n",
         threads, ms[runs / 2], ms[runs / 10], ms[runs * 9 / 10], ms[0], runs);
  free(ms);
  return 0;
}
