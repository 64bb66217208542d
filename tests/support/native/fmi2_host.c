/* A plain C FMI 2.0 co-simulation host (no Python): dlopen(RTLD_NOW) the FMU's binary,
 * instantiate, set String parameters, initialise, 100 steps of h, terminate.
 * Usage: fmi2_host BINARY RESOURCE_URI GUID NAME H [VR=STRING ...] */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    (void)env;
    va_list ap;
    va_start(ap, message);
    fprintf(stdout, "log %s [%d %s] ", name, (int)status, category);
    vfprintf(stdout, message, ap);
    fputc('\n', stdout);
    va_end(ap);
}

#define LOAD(T, f) T f = (T)dlsym(lib, #f); if (!f) { printf("missing %s\n", #f); return 3; }

int main(int argc, char **argv)
{
    if (argc < 6) { fprintf(stderr, "usage\n"); return 2; }
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { printf("dlopen failed: %s\n", dlerror()); return 3; }
    LOAD(fmi2InstantiateTYPE *, fmi2Instantiate)
    LOAD(fmi2SetupExperimentTYPE *, fmi2SetupExperiment)
    LOAD(fmi2EnterInitializationModeTYPE *, fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationModeTYPE *, fmi2ExitInitializationMode)
    LOAD(fmi2DoStepTYPE *, fmi2DoStep)
    LOAD(fmi2TerminateTYPE *, fmi2Terminate)
    LOAD(fmi2FreeInstanceTYPE *, fmi2FreeInstance)
    LOAD(fmi2SetStringTYPE *, fmi2SetString)
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate(argv[4], fmi2CoSimulation, argv[3], argv[2], &cb, fmi2False, fmi2False);
    if (!c) { printf("instantiate failed\n"); return 4; }
    double h = atof(argv[5]), t = 0.0;
    for (int a = 6; a < argc; a++) {           /* String parameters, before initialisation */
        char *eq = strchr(argv[a], '=');
        if (!eq) { printf("bad parameter %s\n", argv[a]); return 2; }
        fmi2ValueReference vr = (fmi2ValueReference)strtoul(argv[a], NULL, 10);
        fmi2String value = eq + 1;
        if (fmi2SetString(c, &vr, 1, &value) > fmi2Warning) { printf("setString %s failed\n", argv[a]); return 4; }
    }
    if (fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) > fmi2Warning ||
        fmi2EnterInitializationMode(c) > fmi2Warning || fmi2ExitInitializationMode(c) > fmi2Warning) {
        printf("initialisation failed\n"); return 5;
    }
    int k;
    for (k = 0; k < 100; k++) {
        t = k * h;          /* counted grid t_k = k h */
        if (fmi2DoStep(c, t, h, fmi2True) > fmi2Warning) { printf("doStep %d failed\n", k); return 6; }
    }
    fmi2Terminate(c);
    fmi2FreeInstance(c);
    printf("ok %d steps\n", k);
    return 0;
}
