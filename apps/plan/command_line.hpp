#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// How cknn-plan and cknn-plan-ompl end on their command line: --help prints the help and exits 0;
// an argument CLI11 rejects prints "<program>: <what is wrong>" and a pointer to --help on stderr
// and exits 2.
// Thread contract: called from main only.
#include <CLI/CLI.hpp>
#include <iostream>
#include <string>

namespace cknn::planner::apps {

/// Parses argv into app. Returns -1 when the program goes on, else the exit status (0 after
/// --help, 2 after a bad argument, its message on stderr prefixed by `program`).
inline int parse_command_line(CLI::App& app, int argc, char** argv, const std::string& program) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp&) {
    std::cout << app.help();
    return 0;
  } catch (const CLI::ParseError& e) {
    std::cerr << program << ": " << e.what() << "\nRun with --help for more information.\n";
    return 2;
  }
  return -1;
}

}  // namespace cknn::planner::apps
