// skyreg serve: nova.astrometry.net's API on skyreg's solver (serve/nova_server.h;
// docs/serve.md). Parses the options, starts the server, prints where it listens.
#include <iostream>
#include <memory>
#include <string>

#include "skyreg/cli/command.h"
#include "skyreg/serve/nova_server.h"

namespace skyreg::cli {

void AddServeCommand(CLI::App& app, int& exit_code) {
  CLI::App* sub = app.add_subcommand(
      "serve",
      "A local service speaking nova.astrometry.net's API (astroquery's AstrometryNet, nova "
      "scripts): uploads solved on a worker queue, jobs kept on disk (docs/serve.md)");
  auto options = std::make_shared<ServeOptions>();
  auto data = std::make_shared<std::string>();
  auto upload_mb = std::make_shared<double>(200);
  sub->add_option("--port", options->port, "TCP port (0: any free port, printed)")->capture_default_str();
  sub->add_option("--bind", options->bind, "address to listen on; not a loopback address only with --api-key")
      ->capture_default_str();
  sub->add_option("--api-key", options->api_key,
                  "the key clients must log in with (/api/login's apikey); without it any key is accepted");
  sub->add_option("--data", *data,
                  "job directory (default $XDG_DATA_HOME/skyreg/serve, else ~/.local/share/skyreg/serve)");
  sub->add_option("--jobs", options->jobs, "solver workers (0: one per core)")->capture_default_str();
  sub->add_option("--max-upload-mb", *upload_mb,
                  "largest upload accepted, in MB (10^6 bytes); written to --data as it arrives, never held in "
                  "memory; a larger one gets HTTP 413")
      ->capture_default_str();
  sub->add_option("--session-days", options->session_lifetime_days,
                  "a login session unused for this many days expires (refused, removed from sessions.json)")
      ->capture_default_str();
  sub->add_option("--max-sessions", options->max_sessions,
                  "sessions kept in sessions.json; a login beyond drops the least recently used")
      ->capture_default_str();
  sub->add_option("--max-queued", options->max_queued_jobs,
                  "jobs waiting or solving; an upload beyond gets HTTP 503 (server busy)")
      ->capture_default_str();
  sub->callback([options, data, upload_mb, &exit_code]() {
    if (!data->empty()) options->data_dir = *data;
    if (!(*upload_mb > 0 && *upload_mb < 1e5)) {
      throw CLI::ValidationError("--max-upload-mb", "expected a size in MB from 0.001 to 100000");
    }
    options->max_upload_bytes = static_cast<int64_t>(*upload_mb * 1e6);
    NovaServer server(*options);
    std::cout << "skyreg serve: listening on http://" << options->bind << ":" << server.port() << "/ (data "
              << server.data_dir().string() << "; " << server.workers() << " solver workers; "
              << server.jobs_on_disk() << " jobs on disk, " << server.resumed() << " queued again)" << std::endl;
    server.Run();
    exit_code = kExitOk;
  });
}

}  // namespace skyreg::cli
