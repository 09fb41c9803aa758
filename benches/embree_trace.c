/*
 * Embree 3 fed ashray's rays: the independent side of `ashray bench --compare-embree`.
 *
 * Reads a ray-set file written by ashray (src/compare_embree.rs, format below), builds an
 * Embree scene of its triangles with the medium-quality builder (or the high-quality one,
 * which makes spatial splits, to set beside `--spatial-splits`), traces the rays with
 * Embree's single-ray and 8-ray packet kernels on THREADS threads, and prints one JSON
 * object: build time, per ray kind (primary: closest hit, shadow: any hit) the time of
 * each kernel, and what the rays found (hit count and sum of hit distances), so that
 * ashray can check that both traced the same rays against the same triangles.
 *
 * File format (little-endian):
 *   "ASHRAYS1"                                   8 bytes
 *   u32 vertices, u32 triangles, u32 rays, u32 0
 *   f32 xyz × vertices
 *   u32 i0 i1 i2 × triangles
 *   rays, 32 bytes each: f32 origin[3], f32 tmax, f32 dir[3], u32 flags
 *     (flags bit 0 set: a shadow ray, which asks only whether anything lies in
 *     0 < t < tmax; the same bit as ashray's QUERY_ANY_HIT)
 *
 * Built by ashray itself (`cc -O3 -march=native … -lembree3 -lpthread`) the first time
 * `--compare-embree` runs.
 *
 * Usage: embree_trace FILE THREADS RUNS [medium|high]
 */
#include <embree3/rtcore.h>
#include <math.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

typedef struct {
    float o[3];
    float tmax;
    float d[3];
    uint32_t flags;
} Ray;

/* Rays are handed to threads in blocks: small enough to balance two threads, a
 * multiple of 8 so that packets never straddle blocks. */
enum { BLOCK = 256 };

typedef struct {
    RTCScene scene;
    const Ray *rays;
    size_t count;
    int shadow;
    int packets;
    float *t; /* per ray: hit distance, or -1 on a miss */
    atomic_size_t next;
} Job;

static double now_ms(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

static void die(const char *what) {
    fprintf(stderr, "embree_trace: %s\n", what);
    exit(1);
}

static void trace_single(Job *j, size_t b, size_t e, struct RTCIntersectContext *ctx) {
    for (size_t i = b; i < e; i++) {
        const Ray *r = &j->rays[i];
        if (j->shadow) {
            struct RTCRay ray = {r->o[0], r->o[1], r->o[2], 0.0f, r->d[0], r->d[1], r->d[2],
                          0.0f, r->tmax, 0xFFFFFFFFu, 0, 0};
            rtcOccluded1(j->scene, ctx, &ray);
            j->t[i] = ray.tfar < 0.0f ? 0.0f : -1.0f;
        } else {
            struct RTCRayHit rh;
            memset(&rh, 0, sizeof rh);
            rh.ray.org_x = r->o[0], rh.ray.org_y = r->o[1], rh.ray.org_z = r->o[2];
            rh.ray.dir_x = r->d[0], rh.ray.dir_y = r->d[1], rh.ray.dir_z = r->d[2];
            rh.ray.tnear = 0.0f;
            rh.ray.tfar = r->tmax;
            rh.ray.mask = 0xFFFFFFFFu;
            rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
            rtcIntersect1(j->scene, ctx, &rh);
            j->t[i] = rh.hit.geomID == RTC_INVALID_GEOMETRY_ID ? -1.0f : rh.ray.tfar;
        }
    }
}

static void trace_packets(Job *j, size_t b, size_t e, struct RTCIntersectContext *ctx) {
    for (size_t p = b; p < e; p += 8) {
        _Alignas(32) int valid[8];
        if (j->shadow) {
            _Alignas(32) struct RTCRay8 ray;
            memset(&ray, 0, sizeof ray);
            for (int k = 0; k < 8; k++) {
                size_t i = p + k;
                valid[k] = i < e ? -1 : 0;
                const Ray *r = &j->rays[i < e ? i : b];
                ray.org_x[k] = r->o[0], ray.org_y[k] = r->o[1], ray.org_z[k] = r->o[2];
                ray.dir_x[k] = r->d[0], ray.dir_y[k] = r->d[1], ray.dir_z[k] = r->d[2];
                ray.tnear[k] = 0.0f;
                ray.tfar[k] = r->tmax;
                ray.mask[k] = 0xFFFFFFFFu;
            }
            rtcOccluded8(valid, j->scene, ctx, &ray);
            for (int k = 0; k < 8 && p + k < e; k++) j->t[p + k] = ray.tfar[k] < 0.0f ? 0.0f : -1.0f;
        } else {
            _Alignas(32) struct RTCRayHit8 rh;
            memset(&rh, 0, sizeof rh);
            for (int k = 0; k < 8; k++) {
                size_t i = p + k;
                valid[k] = i < e ? -1 : 0;
                const Ray *r = &j->rays[i < e ? i : b];
                rh.ray.org_x[k] = r->o[0], rh.ray.org_y[k] = r->o[1], rh.ray.org_z[k] = r->o[2];
                rh.ray.dir_x[k] = r->d[0], rh.ray.dir_y[k] = r->d[1], rh.ray.dir_z[k] = r->d[2];
                rh.ray.tnear[k] = 0.0f;
                rh.ray.tfar[k] = r->tmax;
                rh.ray.mask[k] = 0xFFFFFFFFu;
                rh.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
            }
            rtcIntersect8(valid, j->scene, ctx, &rh);
            for (int k = 0; k < 8 && p + k < e; k++)
                j->t[p + k] = rh.hit.geomID[k] == RTC_INVALID_GEOMETRY_ID ? -1.0f : rh.ray.tfar[k];
        }
    }
}

static void *worker(void *arg) {
    Job *j = arg;
    struct RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    /* Camera rays of neighbouring pixels are coherent; shadow rays to one light mostly
     * are too. Embree's default (incoherent) is what the single-ray kernel uses. */
    if (j->packets && !j->shadow) ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
    for (;;) {
        size_t b = atomic_fetch_add(&j->next, BLOCK);
        if (b >= j->count) break;
        size_t e = b + BLOCK < j->count ? b + BLOCK : j->count;
        if (j->packets)
            trace_packets(j, b, e, &ctx);
        else
            trace_single(j, b, e, &ctx);
    }
    return NULL;
}

static int cmp_double(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static double median(double *v, int n) {
    qsort(v, n, sizeof *v, cmp_double);
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

/* Median wall time of `runs` traces (after one warm-up) of all rays of a kind. */
static double time_kernel(Job *j, int threads, int runs) {
    double *ms = malloc(sizeof(double) * runs);
    pthread_t *th = malloc(sizeof(pthread_t) * threads);
    for (int r = -1; r < runs; r++) {
        atomic_store(&j->next, 0);
        double t0 = now_ms();
        for (int k = 0; k < threads; k++) pthread_create(&th[k], NULL, worker, j);
        for (int k = 0; k < threads; k++) pthread_join(th[k], NULL);
        if (r >= 0) ms[r] = now_ms() - t0;
    }
    double m = median(ms, runs);
    free(ms);
    free(th);
    return m;
}

static void report(const char *name, Job *j, int threads, int runs, int last) {
    double single, packet;
    j->packets = 0;
    single = time_kernel(j, threads, runs);
    size_t hits = 0;
    double sum_t = 0.0;
    for (size_t i = 0; i < j->count; i++)
        if (j->t[i] >= 0.0f) hits++, sum_t += j->t[i];
    j->packets = 1;
    packet = time_kernel(j, threads, runs);
    size_t packet_hits = 0;
    for (size_t i = 0; i < j->count; i++) packet_hits += j->t[i] >= 0.0f;
    printf("\"%s\":{\"rays\":%zu,\"hits\":%zu,\"packet_hits\":%zu,\"sum_t\":%.9g,"
           "\"single_ms\":%.4f,\"packet8_ms\":%.4f}%s",
           name, j->count, hits, packet_hits, sum_t, single, packet, last ? "" : ",");
}

int main(int argc, char **argv) {
    if (argc != 4 && argc != 5) die("usage: embree_trace FILE THREADS RUNS [medium|high]");
    int threads = atoi(argv[2]), runs = atoi(argv[3]);
    int high = argc == 5 && strcmp(argv[4], "high") == 0;
    if (argc == 5 && !high && strcmp(argv[4], "medium") != 0) die("QUALITY is medium or high");
    if (threads < 1 || runs < 1) die("THREADS and RUNS must be positive");
    FILE *f = fopen(argv[1], "rb");
    if (!f) die("cannot open the ray-set file");
    char magic[8];
    uint32_t head[4];
    if (fread(magic, 1, 8, f) != 8 || memcmp(magic, "ASHRAYS1", 8) != 0) die("not an ASHRAYS1 file");
    if (fread(head, 4, 4, f) != 4) die("truncated header");
    uint32_t nv = head[0], nt = head[1], nr = head[2];

    char config[32];
    snprintf(config, sizeof config, "threads=%d", threads);
    RTCDevice dev = rtcNewDevice(config);
    if (!dev) die("rtcNewDevice failed");
    float *verts = malloc((size_t)nv * 12);
    uint32_t *idx = malloc((size_t)nt * 12);
    Ray *rays = malloc((size_t)nr * sizeof(Ray));
    if (fread(verts, 12, nv, f) != nv || fread(idx, 12, nt, f) != nt ||
        fread(rays, sizeof(Ray), nr, f) != nr)
        die("truncated file");
    fclose(f);
    for (size_t i = 0; i < (size_t)nt * 3; i++)
        if (idx[i] >= nv) die("a triangle index is out of range");

    /* Build: one warm-up (Embree starts its thread pool), then the median of `runs`. */
    RTCScene scene = NULL;
    double *build = malloc(sizeof(double) * runs);
    for (int r = -1; r < runs; r++) {
        if (scene) rtcReleaseScene(scene);
        double t0 = now_ms();
        scene = rtcNewScene(dev);
        rtcSetSceneBuildQuality(scene, high ? RTC_BUILD_QUALITY_HIGH : RTC_BUILD_QUALITY_MEDIUM);
        RTCGeometry g = rtcNewGeometry(dev, RTC_GEOMETRY_TYPE_TRIANGLE);
        rtcSetGeometryBuildQuality(g, high ? RTC_BUILD_QUALITY_HIGH : RTC_BUILD_QUALITY_MEDIUM);
        memcpy(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 12, nv),
               verts, (size_t)nv * 12);
        memcpy(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 12, nt), idx,
               (size_t)nt * 12);
        rtcCommitGeometry(g);
        rtcAttachGeometry(scene, g);
        rtcReleaseGeometry(g);
        rtcCommitScene(scene);
        if (r >= 0) build[r] = now_ms() - t0;
    }
    if (rtcGetDeviceError(dev) != RTC_ERROR_NONE) die("Embree reported an error while building");

    /* Primary rays come first in the file, then the shadow rays. */
    size_t primaries = 0;
    while (primaries < nr && !(rays[primaries].flags & 1u)) primaries++;
    float *t = malloc(sizeof(float) * (nr ? nr : 1));
    Job prim = {scene, rays, primaries, 0, 0, t, 0};
    Job shadow = {scene, rays + primaries, nr - primaries, 1, 0, t + primaries, 0};

    printf("{\"embree\":\"%d.%d.%d\",\"quality\":\"%s\",\"threads\":%d,\"runs\":%d,"
           "\"build_ms\":%.4f,",
           RTC_VERSION_MAJOR, RTC_VERSION_MINOR, RTC_VERSION_PATCH, high ? "high" : "medium",
           threads, runs,
           median(build, runs));
    report("primary", &prim, threads, runs, 0);
    report("shadow", &shadow, threads, runs, 1);
    printf("}\n");
    rtcReleaseScene(scene);
    rtcReleaseDevice(dev);
    return 0;
}
