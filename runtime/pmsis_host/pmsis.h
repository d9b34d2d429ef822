/* glider's host implementation of the PMSIS subset its GAP8 backend emits, so the emitted
 * files build unchanged with a host C compiler and with a RISC-V cross-compiler.
 *
 * Declarations follow PMSIS's (the GAP SDK's pmsis.h; looked up, not copied). Semantics:
 *  - the cluster runs one task at a time; pi_cl_team_fork runs the entry for core ids
 *    0..n-1 one after the other (so a worker must not wait on another core inside one
 *    fork; glider's workers never do) and pi_cl_team_barrier returns at once;
 *  - cluster DMA and RAM reads are copies done at once; the _wait calls return;
 *  - the RAM device is an array of the target's HyperRAM size;
 *  - addresses are 32-bit (uint32_t) as on GAP8: on a 64-bit host the emitted code's
 *    static buffers must lie below 4 GB (link with -no-pie); a pointer that does not fit
 *    stops the program with a message.
 * GLIDER_DMA_CHECK (glider_gap8.h) checks every transfer against the buffers the compiler
 * planned and stops naming the layer and tile when one runs past them.
 */
#ifndef GLIDER_PMSIS_HOST_H
#define GLIDER_PMSIS_HOST_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define GLIDER_PMSIS_HOST 1

/* Memory placement attributes: no meaning on the host. */
#define PI_L1
#define PI_L2
#define PI_CL_L1

typedef enum { PI_CL_DMA_DIR_LOC2EXT = 0, PI_CL_DMA_DIR_EXT2LOC = 1 } pi_cl_dma_dir_e;

typedef struct {
  int pending;
  uint64_t done; /* simulated completion time (--target sim) */
} pi_cl_dma_cmd_t;

typedef struct {
  int pending;
  uint64_t done;
} pi_cl_ram_req_t;

struct pi_device {
  void *config;
  void *data;
};

struct pi_cluster_conf {
  int id;
};

struct pi_hyperram_conf {
  int id;
};

struct pi_cluster_task {
  void (*entry)(void *arg);
  void *arg;
};

/* Cluster */
void pi_cluster_conf_init(struct pi_cluster_conf *conf);
void pi_hyperram_conf_init(struct pi_hyperram_conf *conf);
void pi_open_from_conf(struct pi_device *device, void *conf);
int pi_cluster_open(struct pi_device *device);
int pi_cluster_close(struct pi_device *device);
struct pi_cluster_task *pi_cluster_task(struct pi_cluster_task *task, void (*entry)(void *arg), void *arg);
int pi_cluster_send_task_to_cl(struct pi_device *device, struct pi_cluster_task *task);

/* Team */
void pi_cl_team_fork(int nb_cores, void (*entry)(void *arg), void *arg);
void pi_cl_team_barrier(void);
int pi_core_id(void);

/* Cluster DMA (L2 <-> L1). 2-D: `size` bytes in rows of `length` bytes, `stride` apart in
 * external memory and contiguous in local memory. */
void pi_cl_dma_cmd(uint32_t ext, uint32_t loc, uint32_t size, pi_cl_dma_dir_e dir, pi_cl_dma_cmd_t *cmd);
void pi_cl_dma_cmd_2d(uint32_t ext, uint32_t loc, uint32_t size, uint32_t stride, uint32_t length,
                      pi_cl_dma_dir_e dir, pi_cl_dma_cmd_t *cmd);
void pi_cl_dma_cmd_wait(pi_cl_dma_cmd_t *cmd);

/* RAM (L3 HyperRAM) */
int pi_ram_open(struct pi_device *device);
int pi_ram_close(struct pi_device *device);
int pi_ram_alloc(struct pi_device *device, uint32_t *addr, uint32_t size);
void pi_ram_write(struct pi_device *device, uint32_t pi_ram_addr, void *data, uint32_t size);
void pi_cl_ram_read(struct pi_device *device, uint32_t pi_ram_addr, void *addr, uint32_t size, pi_cl_ram_req_t *req);
void pi_cl_ram_read_wait(pi_cl_ram_req_t *req);

/* Performance counters: the host has no cluster clock; the cycle counter reads 0, so a
 * -DGLIDER_LAYER_CYCLES build runs and prints its lines here too. */
typedef enum { PI_PERF_CYCLES = 0 } pi_perf_event_e;
void pi_perf_conf(unsigned events);
void pi_perf_reset(void);
void pi_perf_start(void);
void pi_perf_stop(void);
unsigned int pi_perf_read(int event);

/* glider's checks (used through GLIDER_DMA_CHECK / GLIDER_TILE in glider_gap8.h). */
void glider_host_tile(const char *layer, int32_t tile);
void glider_host_dma_check(const char *what, uint32_t ext, uint32_t ext_base, uint32_t ext_bytes, uint32_t loc,
                           uint32_t loc_base, uint32_t loc_bytes, uint32_t size, uint32_t stride, uint32_t length);
uint32_t glider_host_addr(const void *p);

#ifdef __cplusplus
}
#endif

#endif /* GLIDER_PMSIS_HOST_H */
