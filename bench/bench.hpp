// Benchmark subcommands of build/release/bench_emden (dispatched by bench_main.cpp).
// Each takes the arguments after the subcommand name (argv[0] is the subcommand).
#pragma once

int bench_gravity(int argc, char** argv);           // bench_emden gravity [N...]
int bench_gravity_accuracy(int argc, char** argv);  // bench_emden gravity-accuracy [--all]
int bench_gravity_step(int argc, char** argv);      // bench_emden gravity-step [--plummer N | --file F]
int bench_hydro(int argc, char** argv);            // bench_emden hydro [N...]
