#!/usr/bin/python3
"""A FITS header with a card that cannot be read still solves (issue 21 section 4).

The small-test frame (skyreg simulate --scenario small-test) with one or two header cards
replaced: every variant must exit 0, be solved, carry a warning naming the card and its value,
and put the catalogue stars where the simulator's truth has them (each identified star's
predicted pixel within 0.5 px of its true pixel). Legacy time forms must be read and give the
instant astropy.time reads from the same cards.

Usage: header_hints_test.py SKYREG WORKDIR   (exit 77 = skipped: astropy absent)
"""
import json
import os
import shutil
import subprocess
import sys

try:
    from astropy.io import fits
    from astropy.time import Time
except ImportError:
    print("astropy absent: skipped")
    sys.exit(77)

SKYREG, WORK = sys.argv[1], sys.argv[2]
FAILURES = []


def require(ok, message):
    if not ok:
        FAILURES.append(message)
        print("FAIL " + message)


# {name: (cards to set, cards to delete, text the warnings must hold, method expected)}
CASES = {
    # Legacy time forms: read, no warning, the hinted (az/el) solve as before.
    "date_only_plus_time_obs": ({"DATE-OBS": "2016-12-07", "TIME-OBS": "15:09:29"}, [], None,
                                "hinted-quads"),
    "date_only_plus_ut_spaces": ({"DATE-OBS": "2016-12-07", "UT": "15 09 29.0"}, [], None,
                                 "hinted-quads"),
    "date_card_only": ({"DATE": "2016-12-07T15:09:29"}, ["DATE-OBS"],
                       "FITS DATE (the date the file was written)", "hinted-quads"),
    # Unreadable cards: that hint dropped, the others used (RA/Dec or az/el), or blind.
    "date_obs_us_order": ({"DATE-OBS": "12/31/99", "TIME-OBS": "15:09:29"}, [],
                          "FITS DATE-OBS = '12/31/99', TIME-OBS = '15:09:29'", "hinted-quads"),
    "date_obs_32_13_99": ({"DATE-OBS": "32/13/99"}, [], "FITS DATE-OBS = '32/13/99'",
                          "hinted-quads"),
    "sitelat_abc": ({"SITELAT": "abc"}, [], "FITS SITELAT = 'abc'", "hinted-quads"),
    "objctra_out_of_range": ({"OBJCTRA": "25 00 00"}, [], "FITS OBJCTRA = '25 00 00'",
                             "hinted-quads"),
    "timesys_unknown": ({"TIMESYS": "LOCAL"}, [], "FITS TIMESYS 'LOCAL'", "hinted-quads"),
    "focallen_0": ({"FOCALLEN": 0.0}, [], "FITS FOCALLEN = 0.0", "blind-index"),
    "no_pointing_left": ({"OBJCTALT": 95.0, "OBJCTRA": "25 00 00"}, [],
                         "FITS OBJCTAZ = 146.394058083841, OBJCTALT = 95.0", "blind-index"),
    "site_and_radec_bad": ({"SITELAT": "abc", "OBJCTDEC": "+91 00 00"}, [],
                           "the az/el pointing (FITS OBJCTAZ/OBJCTALT) is not used",
                           "blind-index"),
}


def main():
    shutil.rmtree(WORK, ignore_errors=True)
    os.makedirs(WORK)
    sim = os.path.join(WORK, "sim")
    subprocess.run([SKYREG, "simulate", "--scenario", "small-test", "--out", sim], check=True,
                   stdout=subprocess.DEVNULL)
    frame = os.path.join(sim, "small_e1.fits")
    truth = json.load(open(os.path.join(sim, "small_e1.truth.json")))
    true_px = {s["id"]: (s["u_px"], s["v_px"]) for s in truth["stars"] if s["in_image"]}
    for name, (set_cards, delete_cards, warning, method) in CASES.items():
        path = os.path.join(WORK, name + ".fits")
        with fits.open(frame) as hdul:
            header = hdul[0].header
            for key in delete_cards:
                del header[key]
            for key, value in set_cards.items():
                header[key] = value
            hdul.writeto(path)
        out = os.path.join(WORK, name + ".json")
        run = subprocess.run([SKYREG, "solve", path, "--json", out], capture_output=True,
                             text=True)
        require(run.returncode == 0, "%s: exit %d, expected 0: %s" % (name, run.returncode,
                                                                      run.stderr[-500:]))
        if run.returncode != 0:
            continue
        doc = json.load(open(out))
        warnings = doc["warnings"]
        require(doc["solved"], "%s: not solved: %s" % (name, doc.get("reason")))
        require(doc["method"] == method, "%s: method %s, expected %s" % (name, doc["method"],
                                                                         method))
        if warning is None:
            require(not warnings, "%s: unexpected warnings %s" % (name, warnings))
        else:
            require(any(warning in w for w in warnings),
                    "%s: no warning holds %r: %s" % (name, warning, warnings))
            require(all(w in run.stderr for w in warnings),
                    "%s: warnings not all printed on stderr" % name)
        # The time read from the cards, against astropy.time reading the same cards.
        if "time" in doc["hints"] and name.startswith(("date_only", "date_card")):
            date = set_cards.get("DATE-OBS", set_cards.get("DATE"))
            clock = set_cards.get("TIME-OBS", set_cards.get("UT", "")).replace(" ", ":")
            expected = Time(date + ("T" + clock if clock else ""), scale="utc").isot
            require(doc["hints"]["time"]["utc"].rstrip("Z") == expected,
                    "%s: time %s, astropy %s" % (name, doc["hints"]["time"]["utc"], expected))
        # The solution against the simulator's truth.
        worst, matched = 0.0, 0
        for star in doc["stars"]:
            if star["outlier"] or star["catalog_id"] not in true_px:
                continue
            u, v = true_px[star["catalog_id"]]
            worst = max(worst, abs(star["predicted_u_px"] - u), abs(star["predicted_v_px"] - v))
            matched += 1
        require(matched >= 20 and worst < 0.5,
                "%s: %d identified stars, worst predicted-vs-true %.3f px" % (name, matched, worst))
        print("%-26s %s %s, %d stars, worst %.3f px, %d warning(s)" % (
            name, doc["method"], "solved" if doc["solved"] else "NOT solved", matched, worst,
            len(warnings)))
    if FAILURES:
        print("%d failure(s)" % len(FAILURES))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
