// conesight: the command line of the camera perception system.

#include <CLI/CLI.hpp>
#include <exception>
#include <iostream>

#include "commands.h"
#include "conesight/core/result.h"
#include "conesight/core/version.h"

int main(int argc, char** argv) {
  CLI::App app{
      "conesight: camera perception for Formula Student Driverless cars, with its own "
      "synthetic world."};
  app.name("conesight");
  app.set_version_flag("--version", std::string("conesight ") + conesight::kVersion);
  app.require_subcommand(1);
  try {
    conesight::cli::add_simulate_command(app);
    conesight::cli::add_dataset_command(app);
    conesight::cli::add_eval_command(app);
    conesight::cli::add_anchors_command(app);
    conesight::cli::add_train_command(app);
    conesight::cli::add_export_command(app);
    conesight::cli::add_run_command(app);
    conesight::cli::add_demo_command(app);
    conesight::cli::add_bench_command(app);
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const std::exception& e) {
    std::cerr << "conesight: error: " << e.what() << "\n";
    return 1;
  } catch (...) {
    std::cerr << "conesight: error: unknown failure\n";
    return 1;
  }
  return 0;
}
