/* benchmarks/stress_shutdown.py --force-race: an LD_PRELOAD shim that forces the
 * interleaving of the Fast DDS 2.14 lock-up (docs/hardening.md, "Signals"), with the real
 * Fast DDS and rmw code:
 * - GraphCache::remove_entity (called by rmw_fastrtps's participant listener, inside Fast
 *   DDS's Sentry, when a remote endpoint goes away) marks itself in flight and sleeps
 *   FORCE_RACE_MS before doing its work;
 * - DomainParticipant::set_listener(nullptr) (rmw's destroy_participant) waits, up to 5 s,
 *   until such a callback is in flight, then calls the real one.
 * Nothing else is changed: whether set_listener then returns is Fast DDS's own doing. */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
static atomic_int inflight;
static void nap(long ms) { struct timespec ts = {ms / 1000, (ms % 1000) * 1000000L}; nanosleep(&ts, 0); }
static void *sym(const char *lib, const char *name) {
  void *h = dlopen(lib, RTLD_LAZY | RTLD_NOLOAD);
  void *f = dlsym(h ? h : RTLD_NEXT, name);
  if (!f) abort();
  return f;
}
int _ZN14rmw_dds_common10GraphCache13remove_entityERK9rmw_gid_sb(void *self, const void *gid, int r) {
  static int (*real)(void *, const void *, int);
  if (!real) real = sym("librmw_dds_common.so", "_ZN14rmw_dds_common10GraphCache13remove_entityERK9rmw_gid_sb");
  const char *ms = getenv("FORCE_RACE_MS");
  atomic_fetch_add(&inflight, 1);
  nap(ms ? atol(ms) : 300);
  int ret = real(self, gid, r);
  atomic_fetch_sub(&inflight, 1);
  return ret;
}
int _ZN8eprosima7fastdds3dds17DomainParticipant12set_listenerEPNS1_25DomainParticipantListenerE(void *self, void *listener) {
  static int (*real)(void *, void *);
  if (!real) real = sym("libfastrtps.so.2.14", "_ZN8eprosima7fastdds3dds17DomainParticipant12set_listenerEPNS1_25DomainParticipantListenerE");
  if (listener == NULL) {
    int waited = 0;
    while (!atomic_load(&inflight) && waited < 5000) { nap(1); waited++; }
    fprintf(stderr, "[force-race] set_listener(nullptr) with %d callback(s) in flight (waited %d ms)\n", atomic_load(&inflight), waited);
  }
  return real(self, listener);
}
