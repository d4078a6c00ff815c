/* A "foreign" FMI 2.0 Co-Simulation FMU for the master's tests: it wraps another FMU's
 * binary and shows its Real variables under other value references and in other units,
 * the way a CarSim or Simulink export of the same vehicle would (km/h where the inner FMU
 * has m/s, deg where it has rad, ...). The values it returns really are in its units.
 *
 * Configuration: <resources>/wrap.txt, read by fmi2Instantiate:
 *   inner <file in resources/>       the wrapped binary (dlopen RTLD_LOCAL)
 *   guid <GUID>                      the GUID the wrapped binary expects
 *   real <outer vr> <inner vr> <factor> <offset>   outer = factor * inner + offset
 * Real value references not listed are refused; Integer, Boolean and String value
 * references are passed through unchanged. The inner FMU gets the same resource location.
 */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmi2Component;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef const char *fmi2String;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;

#define EXPORT __attribute__((visibility("default")))
#define MAXR 512

typedef fmi2Component (*Inst)(fmi2String, int, fmi2String, fmi2String, const void *, fmi2Boolean, fmi2Boolean);
typedef void (*Free)(fmi2Component);
typedef fmi2Status (*Dbg)(fmi2Component, fmi2Boolean, size_t, const fmi2String *);
typedef fmi2Status (*Setup)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real);
typedef fmi2Status (*Plain)(fmi2Component);
typedef fmi2Status (*GetR)(fmi2Component, const fmi2ValueReference *, size_t, fmi2Real *);
typedef fmi2Status (*SetR)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2Real *);
typedef fmi2Status (*GetI)(fmi2Component, const fmi2ValueReference *, size_t, fmi2Integer *);
typedef fmi2Status (*SetI)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2Integer *);
typedef fmi2Status (*GetS)(fmi2Component, const fmi2ValueReference *, size_t, fmi2String *);
typedef fmi2Status (*SetS)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2String *);
typedef fmi2Status (*Step)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
typedef fmi2Status (*BStat)(fmi2Component, int, fmi2Boolean *);

typedef struct {
    void *lib;
    fmi2Component c;
    Free free_; Dbg dbg; Setup setup; Plain enter, exit_, term, reset;
    GetR getr; SetR setr; GetI geti; SetI seti; GetI getb; SetI setb; GetS gets; SetS sets;
    Step step; BStat bstat;
    size_t nr;
    unsigned outer[MAXR], inner[MAXR];
    double factor[MAXR], offset[MAXR];
} W;

static int lookup(W *w, unsigned vr, size_t *k) {
    size_t i;
    for (i = 0; i < w->nr; i++) if (w->outer[i] == vr) { *k = i; return 1; }
    return 0;
}

/* file:///a%20b/resources/ -> /a b/resources/ */
static void uri_to_path(const char *uri, char *out, size_t n) {
    size_t o = 0;
    if (strncmp(uri, "file://", 7) == 0) uri += 7;
    while (*uri && o + 1 < n) {
        if (uri[0] == '%' && uri[1] && uri[2]) {
            char hex[3] = {uri[1], uri[2], 0};
            out[o++] = (char)strtol(hex, NULL, 16);
            uri += 3;
        } else {
            out[o++] = *uri++;
        }
    }
    out[o] = 0;
}

#define SYM(field, type, name) if (!(w->field = (type)dlsym(w->lib, name))) goto fail;

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

EXPORT fmi2Component fmi2Instantiate(fmi2String name, int type, fmi2String guid, fmi2String res,
                                     const void *cb, fmi2Boolean visible, fmi2Boolean logging) {
    char dir[4096], path[4200], line[512], inner_guid[256] = "", so[256] = "";
    FILE *f;
    W *w;
    Inst inst;
    (void)guid;
    if (!res) return NULL;
    uri_to_path(res, dir, sizeof dir);
    snprintf(path, sizeof path, "%s/wrap.txt", dir);
    f = fopen(path, "r");
    if (!f) return NULL;
    w = (W *)calloc(1, sizeof(W));
    if (!w) { fclose(f); return NULL; }
    while (fgets(line, sizeof line, f)) {
        unsigned a, b; double fa, of;
        if (sscanf(line, "inner %255s", so) == 1) continue;
        if (sscanf(line, "guid %255s", inner_guid) == 1) continue;
        if (sscanf(line, "real %u %u %lf %lf", &a, &b, &fa, &of) == 4 && w->nr < MAXR) {
            w->outer[w->nr] = a; w->inner[w->nr] = b; w->factor[w->nr] = fa; w->offset[w->nr] = of;
            w->nr++;
        }
    }
    fclose(f);
    snprintf(path, sizeof path, "%s/%s", dir, so);
    w->lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!w->lib) goto fail;
    if (!(inst = (Inst)dlsym(w->lib, "fmi2Instantiate"))) goto fail;
    SYM(free_, Free, "fmi2FreeInstance") SYM(dbg, Dbg, "fmi2SetDebugLogging")
    SYM(setup, Setup, "fmi2SetupExperiment") SYM(enter, Plain, "fmi2EnterInitializationMode")
    SYM(exit_, Plain, "fmi2ExitInitializationMode") SYM(term, Plain, "fmi2Terminate")
    SYM(reset, Plain, "fmi2Reset") SYM(getr, GetR, "fmi2GetReal") SYM(setr, SetR, "fmi2SetReal")
    SYM(geti, GetI, "fmi2GetInteger") SYM(seti, SetI, "fmi2SetInteger")
    SYM(getb, GetI, "fmi2GetBoolean") SYM(setb, SetI, "fmi2SetBoolean")
    SYM(gets, GetS, "fmi2GetString") SYM(sets, SetS, "fmi2SetString")
    SYM(step, Step, "fmi2DoStep") SYM(bstat, BStat, "fmi2GetBooleanStatus")
    w->c = inst(name, type, inner_guid, res, cb, visible, logging);
    if (!w->c) goto fail;
    return w;
fail:
    if (w->lib) dlclose(w->lib);
    free(w);
    return NULL;
}

EXPORT void fmi2FreeInstance(fmi2Component c) {
    W *w = (W *)c;
    if (!w) return;
    w->free_(w->c);
    dlclose(w->lib);
    free(w);
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) {
    return ((W *)c)->dbg(((W *)c)->c, on, n, cats);
}
EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real t0, fmi2Boolean sd, fmi2Real t1) {
    return ((W *)c)->setup(((W *)c)->c, td, tol, t0, sd, t1);
}
EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return ((W *)c)->enter(((W *)c)->c); }
EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) { return ((W *)c)->exit_(((W *)c)->c); }
EXPORT fmi2Status fmi2Terminate(fmi2Component c) { return ((W *)c)->term(((W *)c)->c); }
EXPORT fmi2Status fmi2Reset(fmi2Component c) { return ((W *)c)->reset(((W *)c)->c); }

EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    W *w = (W *)c; size_t i, k; fmi2Status s;
    for (i = 0; i < n; i++) {
        if (!lookup(w, vr[i], &k)) return fmi2Error;
        s = w->getr(w->c, &w->inner[k], 1, &v[i]);
        if (s > fmi2Warning) return s;
        v[i] = w->factor[k] * v[i] + w->offset[k];
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    W *w = (W *)c; size_t i, k; fmi2Status s; double x;
    for (i = 0; i < n; i++) {
        if (!lookup(w, vr[i], &k)) return fmi2Error;
        x = (v[i] - w->offset[k]) / w->factor[k];
        s = w->setr(w->c, &w->inner[k], 1, &x);
        if (s > fmi2Warning) return s;
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) { return ((W *)c)->geti(((W *)c)->c, vr, n, v); }
EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) { return ((W *)c)->seti(((W *)c)->c, vr, n, v); }
EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) { return ((W *)c)->getb(((W *)c)->c, vr, n, v); }
EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) { return ((W *)c)->setb(((W *)c)->c, vr, n, v); }
EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) { return ((W *)c)->gets(((W *)c)->c, vr, n, v); }
EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) { return ((W *)c)->sets(((W *)c)->c, vr, n, v); }
EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean np) { return ((W *)c)->step(((W *)c)->c, t, h, np); }
EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, int s, fmi2Boolean *v) { return ((W *)c)->bstat(((W *)c)->c, s, v); }

/* Not offered (canGetAndSetFMUstate etc. are false in the wrapper's modelDescription). */
EXPORT fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2Error; }
EXPORT fmi2Status fmi2GetStatus(fmi2Component c, int s, fmi2Status *v) { (void)c; (void)s; (void)v; return fmi2Error; }
EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, int s, fmi2Real *v) { (void)c; (void)s; (void)v; return fmi2Error; }
EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, int s, fmi2Integer *v) { (void)c; (void)s; (void)v; return fmi2Error; }
EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, int s, fmi2String *v) { (void)c; (void)s; (void)v; return fmi2Error; }
EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, void **s) { (void)c; (void)s; return fmi2Error; }
EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, void *s) { (void)c; (void)s; return fmi2Error; }
EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, void **s) { (void)c; (void)s; return fmi2Error; }
EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, void *s, size_t *n) { (void)c; (void)s; (void)n; return fmi2Error; }
EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, void *s, char b[], size_t n) { (void)c; (void)s; (void)b; (void)n; return fmi2Error; }
EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const char b[], size_t n, void **s) { (void)c; (void)b; (void)n; (void)s; return fmi2Error; }
EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference a[], size_t na, const fmi2ValueReference b[], size_t nb, const fmi2Real dv[], fmi2Real df[]) {
    (void)c; (void)a; (void)na; (void)b; (void)nb; (void)dv; (void)df; return fmi2Error;
}
EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], const fmi2Real v[]) {
    (void)c; (void)vr; (void)n; (void)o; (void)v; return fmi2Error;
}
EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], fmi2Real v[]) {
    (void)c; (void)vr; (void)n; (void)o; (void)v; return fmi2Error;
}
