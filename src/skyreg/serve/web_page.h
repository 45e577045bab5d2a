// skyreg/serve/web_page.h: the page `skyreg serve` answers at "/" (docs/serve.md).
//
// One self-contained HTML document (no external scripts, styles or fonts: the server may run
// without internet): drop an image or star list (or choose one), it is sent through the same
// nova API the clients use (/api/login, /api/upload), the job's status is polled
// (/api/jobs/N/info) and, when solved, the calibration (centre in degrees and h:m:s / d:m:s,
// pixel scale, field size, orientation, parity, the named stars) and links to the WCS, the new
// FITS, .corr and .rdls files are shown, and for an image the annotated picture
// (/annotated_display/N). "/?job=N" shows job N without an upload. An API key
// field is shown for servers started with --api-key.
#pragma once

namespace skyreg {

const char* ServeWebPage();

}  // namespace skyreg
