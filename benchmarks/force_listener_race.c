/* benchmarks/stress_shutdown.py --force-race: an LD_PRELOAD shim that forces the
 * interleaving of the Fast DDS 2.14 lock-up (docs/hardening.md, "Signals") once per
 * process, with the real Fast DDS and rmw code:
 * - the first DomainParticipant::set_listener(nullptr) (rmw's destroy_participant) first
 *   waits, up to FORCE_RACE_WAIT_MS (2000), for a remote endpoint's removal to arrive;
 * - that removal's GraphCache::remove_entity (called by rmw_fastrtps's participant
 *   listener inside Fast DDS's Sentry: callback_counter_ 1) lets set_listener go on and
 *   sleeps FORCE_RACE_MS (300) before doing its work, so set_listener starts while the
 *   callback runs. Every other call is passed through untouched.
 * It prints a line when it starts waiting and one saying whether a callback was in
 * flight. What set_listener does then is Fast DDS's own doing. */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

static atomic_int waiting;   /* set_listener(nullptr) waits for a callback */
static atomic_int inflight;  /* the held callback runs */
static atomic_int done;      /* the race was tried once */

static void nap(long ms) {
  struct timespec ts = {ms / 1000, (ms % 1000) * 1000000L};
  nanosleep(&ts, 0);
}
static long env_ms(const char *name, long fallback) {
  const char *v = getenv(name);
  return v ? atol(v) : fallback;
}
static void *sym(const char *lib, const char *name) {
  /* the rmw's libraries are dlopen'ed RTLD_LOCAL: ask the loaded one by name */
  void *h = dlopen(lib, RTLD_LAZY | RTLD_NOLOAD);
  void *f = dlsym(h ? h : RTLD_NEXT, name);
  if (!f) abort();
  return f;
}

int _ZN14rmw_dds_common10GraphCache13remove_entityERK9rmw_gid_sb(void *self, const void *gid,
                                                                  int is_reader) {
  static int (*real)(void *, const void *, int);
  if (!real)
    real = sym("librmw_dds_common.so",
               "_ZN14rmw_dds_common10GraphCache13remove_entityERK9rmw_gid_sb");
  int expected = 1;
  if (atomic_compare_exchange_strong(&waiting, &expected, 0)) {
    atomic_store(&inflight, 1);
    nap(env_ms("FORCE_RACE_MS", 300));
    int ret = real(self, gid, is_reader);
    atomic_store(&inflight, 0);
    return ret;
  }
  return real(self, gid, is_reader);
}

int _ZN8eprosima7fastdds3dds17DomainParticipant12set_listenerEPNS1_25DomainParticipantListenerE(
    void *self, void *listener) {
  static int (*real)(void *, void *);
  if (!real)
    real = sym("libfastrtps.so.2.14",
               "_ZN8eprosima7fastdds3dds17DomainParticipant12set_listenerEPNS1_25DomainParticipantListenerE");
  if (listener == NULL && !atomic_exchange(&done, 1)) {
    long limit = env_ms("FORCE_RACE_WAIT_MS", 2000), waited = 0;
    fprintf(stderr, "[force-race] set_listener(nullptr) waits for a removal\n");
    atomic_store(&waiting, 1);
    while (atomic_load(&waiting) && waited < limit) {
      nap(1);
      waited++;
    }
    atomic_store(&waiting, 0);
    nap(5);  /* the held callback is inside its Sentry by now */
    fprintf(stderr, "[force-race] set_listener(nullptr) with %d callback(s) in flight "
            "(waited %ld ms)\n", atomic_load(&inflight), waited);
  }
  return real(self, listener);
}
