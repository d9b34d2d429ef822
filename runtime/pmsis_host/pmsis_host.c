/* glider's host PMSIS subset. See pmsis.h. */
#include "pmsis.h"

#ifdef GLIDER_SIM
#include "glider_sim.h" /* --target sim: the same emulation, with simulated time */
#endif

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifndef GLIDER_HOST_RAM_BYTES
#define GLIDER_HOST_RAM_BYTES (8u << 20) /* the AI-deck's 8 MB HyperRAM */
#endif

static int current_core;
static const char *current_layer = "(none)";
static int32_t current_tile = -1;
static uint32_t ram_used;
static unsigned char ram[GLIDER_HOST_RAM_BYTES];

static void fail(const char *what) {
  fprintf(stderr, "glider host runtime: layer %s, tile %ld: %s\n", current_layer, (long)current_tile, what);
  fflush(stderr);
  abort();
}

static void *ptr(uint32_t addr) { return (void *)(uintptr_t)addr; }

uint32_t glider_host_addr(const void *p) {
  const uintptr_t a = (uintptr_t)p;
  if ((uintptr_t)(uint32_t)a != a) fail("a buffer lies above 4 GB: GAP8 addresses are 32-bit (link the host build with -no-pie)");
  return (uint32_t)a;
}

void glider_host_tile(const char *layer, int32_t tile) {
  current_layer = layer;
  current_tile = tile;
#ifdef GLIDER_SIM
  glider_sim_layer(layer, tile);
#endif
}

void glider_host_dma_check(const char *what, uint32_t ext, uint32_t ext_base, uint32_t ext_bytes, uint32_t loc,
                           uint32_t loc_base, uint32_t loc_bytes, uint32_t size, uint32_t stride, uint32_t length) {
  char msg[320];
  uint64_t rows, ext_end;
  if (size == 0 || length == 0 || size % length != 0) {
    snprintf(msg, sizeof msg, "%s DMA of %lu bytes in rows of %lu is malformed", what, (unsigned long)size,
             (unsigned long)length);
    fail(msg);
  }
  rows = size / length;
  ext_end = (uint64_t)ext + (rows - 1) * (uint64_t)stride + length;
  if (ext < ext_base || ext_end > (uint64_t)ext_base + ext_bytes) {
    snprintf(msg, sizeof msg, "%s DMA reads or writes external bytes [%lu, %llu) of a %lu-byte buffer (offset %ld): past the buffer",
             what, (unsigned long)(ext - ext_base), (unsigned long long)(ext_end - ext_base), (unsigned long)ext_bytes,
             (long)((int64_t)ext - (int64_t)ext_base));
    fail(msg);
  }
  if (loc < loc_base || (uint64_t)loc + size > (uint64_t)loc_base + loc_bytes) {
    snprintf(msg, sizeof msg, "%s DMA of %lu bytes at L1 offset %ld overflows its %lu-byte L1 buffer", what,
             (unsigned long)size, (long)((int64_t)loc - (int64_t)loc_base), (unsigned long)loc_bytes);
    fail(msg);
  }
}

void pi_cluster_conf_init(struct pi_cluster_conf *conf) { conf->id = 0; }
void pi_hyperram_conf_init(struct pi_hyperram_conf *conf) { conf->id = 0; }
void pi_open_from_conf(struct pi_device *device, void *conf) {
  device->config = conf;
  device->data = NULL;
}
int pi_cluster_open(struct pi_device *device) {
  (void)device;
  return 0;
}
int pi_cluster_close(struct pi_device *device) {
  (void)device;
  return 0;
}
struct pi_cluster_task *pi_cluster_task(struct pi_cluster_task *task, void (*entry)(void *arg), void *arg) {
  task->entry = entry;
  task->arg = arg;
  return task;
}
int pi_cluster_send_task_to_cl(struct pi_device *device, struct pi_cluster_task *task) {
  (void)device;
  current_core = 0;
  task->entry(task->arg);
  return 0;
}

void pi_cl_team_fork(int nb_cores, void (*entry)(void *arg), void *arg) {
  int core;
#ifdef GLIDER_SIM
  glider_sim_fork_begin(nb_cores);
#endif
  for (core = 0; core < nb_cores; ++core) {
    current_core = core;
#ifdef GLIDER_SIM
    glider_sim_core(core);
#endif
    entry(arg);
  }
  current_core = 0;
#ifdef GLIDER_SIM
  glider_sim_fork_end();
#endif
}
void pi_cl_team_barrier(void) {}
int pi_core_id(void) { return current_core; }

void pi_perf_conf(unsigned events) { (void)events; }
void pi_perf_reset(void) {}
void pi_perf_start(void) {}
void pi_perf_stop(void) {}
unsigned int pi_perf_read(int event) {
  (void)event;
  return 0;
}

void pi_cl_dma_cmd(uint32_t ext, uint32_t loc, uint32_t size, pi_cl_dma_dir_e dir, pi_cl_dma_cmd_t *cmd) {
  if (dir == PI_CL_DMA_DIR_EXT2LOC) {
    memcpy(ptr(loc), ptr(ext), size);
  } else {
    memcpy(ptr(ext), ptr(loc), size);
  }
  cmd->pending = 0;
#ifdef GLIDER_SIM
  cmd->done = glider_sim_dma(dir == PI_CL_DMA_DIR_EXT2LOC ? GLIDER_SIM_L2_TO_L1 : GLIDER_SIM_L1_TO_L2, size);
#endif
}

void pi_cl_dma_cmd_2d(uint32_t ext, uint32_t loc, uint32_t size, uint32_t stride, uint32_t length,
                      pi_cl_dma_dir_e dir, pi_cl_dma_cmd_t *cmd) {
  uint32_t done;
  if (length == 0 || size % length != 0) fail("2-D DMA whose size is not a whole number of rows");
  for (done = 0; done < size; done += length) {
    const uint32_t row = done / length;
    if (dir == PI_CL_DMA_DIR_EXT2LOC) {
      memcpy(ptr(loc + done), ptr(ext + row * stride), length);
    } else {
      memcpy(ptr(ext + row * stride), ptr(loc + done), length);
    }
  }
  cmd->pending = 0;
#ifdef GLIDER_SIM
  cmd->done = glider_sim_dma(dir == PI_CL_DMA_DIR_EXT2LOC ? GLIDER_SIM_L2_TO_L1 : GLIDER_SIM_L1_TO_L2, size);
#endif
}

void pi_cl_dma_cmd_wait(pi_cl_dma_cmd_t *cmd) {
  cmd->pending = 0;
#ifdef GLIDER_SIM
  glider_sim_wait(cmd->done);
#endif
}

int pi_ram_open(struct pi_device *device) {
  device->data = ram;
  ram_used = 0;
  return 0;
}
int pi_ram_close(struct pi_device *device) {
  device->data = NULL;
  return 0;
}
int pi_ram_alloc(struct pi_device *device, uint32_t *addr, uint32_t size) {
  (void)device;
  if (size > GLIDER_HOST_RAM_BYTES - ram_used) return -1;
  *addr = ram_used;
  ram_used += (size + 7u) & ~7u;
  return 0;
}
void pi_ram_write(struct pi_device *device, uint32_t pi_ram_addr, void *data, uint32_t size) {
  (void)device;
  if (pi_ram_addr > ram_used || size > ram_used - pi_ram_addr) fail("pi_ram_write outside the allocated HyperRAM");
  memcpy(ram + pi_ram_addr, data, size);
}
void pi_cl_ram_read(struct pi_device *device, uint32_t pi_ram_addr, void *addr, uint32_t size, pi_cl_ram_req_t *req) {
  (void)device;
  if (pi_ram_addr > ram_used || size > ram_used - pi_ram_addr) fail("pi_cl_ram_read outside the allocated HyperRAM");
  memcpy(addr, ram + pi_ram_addr, size);
  req->pending = 0;
#ifdef GLIDER_SIM
  req->done = glider_sim_dma(GLIDER_SIM_L3_TO_L2, size);
#endif
}
void pi_cl_ram_read_wait(pi_cl_ram_req_t *req) {
  req->pending = 0;
#ifdef GLIDER_SIM
  glider_sim_wait(req->done);
#endif
}
