//! Bad-input cases: dataset folders (board.toml, ranges.csv, images).

use super::fixtures::*;

pub fn cases() -> Vec<Case> {
    vec![
        // ---------------------------------------------------------------- dataset folder
        c(
            "dataset folder",
            "not a folder",
            vec![],
            Run::Lib("lrfcal::io::Dataset::open(\"ds\")", open_dataset),
            1,
            &["ds", "not found", "dataset folder"],
        ),
        c(
            "board.toml",
            "missing",
            vec![
                file("ds/ranges.csv", RANGES),
                file("ds/images/0001.png", png(64, 48)),
            ],
            Run::Lib("lrfcal::io::Dataset::open(\"ds\")", open_dataset),
            1,
            &["board.toml", "not found", "cols = 10"],
        ),
        c(
            "board.toml",
            "wrong type (cols = \"ten\")",
            dataset(
                "cols = \"ten\"\nrows = 3\nsquare_mm = 10\n",
                RANGES,
                two_pngs(),
            ),
            Run::Lib("lrfcal::io::Dataset::open(\"ds\")", open_dataset),
            1,
            &["board.toml", "line 1"],
        ),
        c(
            "board.toml",
            "zero square size",
            dataset("cols = 4\nrows = 3\nsquare_mm = 0\n", RANGES, two_pngs()),
            Run::Lib("lrfcal::io::Dataset::open(\"ds\")", open_dataset),
            1,
            &["board.toml", "square_mm"],
        ),
        c(
            "board.toml",
            "square_mm = nan",
            dataset("cols = 4\nrows = 3\nsquare_mm = nan\n", RANGES, two_pngs()),
            Run::Lib("lrfcal::io::Dataset::open(\"ds\")", open_dataset),
            1,
            &["board.toml", "square_mm"],
        ),
        c(
            "board.toml",
            "empty file",
            dataset("", RANGES, two_pngs()),
            Run::Lib("lrfcal::io::Dataset::open(\"ds\")", open_dataset),
            1,
            &["board.toml"],
        ),
        c(
            "ranges.csv",
            "missing",
            vec![
                file("ds/board.toml", BOARD),
                file("ds/images/0001.png", png(64, 48)),
            ],
            Run::Lib("lrfcal::io::Dataset::open(\"ds\")", open_dataset),
            1,
            &["ranges.csv", "not found", "image,range_mm"],
        ),
        c(
            "ranges.csv",
            "BOM and CRLF (accepted)",
            dataset(
                BOARD,
                "\u{feff}image,range_mm\r\n0001.png,1000\r\n0002.png,1100\r\n",
                two_pngs(),
            ),
            Run::Lib("lrfcal::io::Dataset::open(\"ds\")", open_dataset),
            0,
            &[],
        ),
        c(
            "ranges.csv",
            "duplicate image name",
            dataset(
                BOARD,
                "image,range_mm\n0001.png,1000\n0002.png,1100\n0001.png,1200\n",
                two_pngs(),
            ),
            Run::Lib("lrfcal::io::Dataset::open(\"ds\")", open_dataset),
            1,
            &["ranges.csv", "line 4", "0001.png", "line 2"],
        ),
        c(
            "ranges.csv",
            "range NaN",
            dataset(
                BOARD,
                "image,range_mm\n0001.png,nan\n0002.png,1100\n",
                two_pngs(),
            ),
            Run::Lib("lrfcal::io::Dataset::open(\"ds\")", open_dataset),
            1,
            &["ranges.csv", "line 2"],
        ),
        c(
            "ranges.csv",
            "negative range",
            dataset(
                BOARD,
                "image,range_mm\n0001.png,-1000\n0002.png,1100\n",
                two_pngs(),
            ),
            Run::Lib("lrfcal::io::Dataset::open(\"ds\")", open_dataset),
            1,
            &["ranges.csv", "line 2"],
        ),
        c(
            "ranges.csv",
            "wrong header",
            dataset(BOARD, "file;range\n0001.png;1000\n", two_pngs()),
            Run::Lib("lrfcal::io::Dataset::open(\"ds\")", open_dataset),
            1,
            &["ranges.csv", "line 1"],
        ),
        c(
            "ranges.csv",
            "listed image missing (a warning)",
            dataset(
                BOARD,
                "image,range_mm\n0001.png,1000\n0002.png,1100\n0003.png,1200\n",
                two_pngs(),
            ),
            Run::Lib("lrfcal::io::Dataset::open(\"ds\")", open_dataset),
            0,
            &["ranges.csv", "line 4", "0003.png"],
        ),
        c(
            "images",
            "extra image not listed (a warning)",
            dataset(
                BOARD,
                RANGES,
                vec![
                    ("0001.png", png(64, 48)),
                    ("0002.png", png(64, 48)),
                    ("0009.png", png(64, 48)),
                ],
            ),
            Run::Lib("lrfcal::io::Dataset::open(\"ds\")", open_dataset),
            0,
            &["0009.png", "not listed"],
        ),
        c(
            "images",
            "no image listed",
            dataset(BOARD, "image,range_mm\n", two_pngs()),
            Run::Lib("lrfcal::io::Dataset::open(\"ds\")", open_dataset),
            1,
            &["ds", "no usable views"],
        ),
        c(
            "images",
            "different image sizes",
            dataset(
                BOARD,
                RANGES,
                vec![("0001.png", png(64, 48)), ("0002.png", png(48, 64))],
            ),
            Run::Lib("lrfcal::io::Dataset::open(\"ds\")", open_dataset),
            1,
            &["0002.png", "48x64", "64x48"],
        ),
        c(
            "images",
            "truncated PNG",
            dataset(
                BOARD,
                RANGES,
                vec![
                    ("0001.png", png(64, 48)),
                    ("0002.png", {
                        let p = png(64, 48);
                        p[..p.len() * 2 / 3].to_vec()
                    }),
                ],
            ),
            Run::Lib("lrfcal::io::load_image(each image)", decode_dataset),
            1,
            &["0002.png", "truncated or corrupt"],
        ),
        c(
            "images",
            "truncated JPEG",
            dataset(
                BOARD,
                "image,range_mm\n0001.jpg,1000\n",
                vec![("0001.jpg", {
                    let p = jpeg(64, 48);
                    p[..p.len() / 2].to_vec()
                })],
            ),
            Run::Lib("lrfcal::io::load_image(each image)", decode_dataset),
            1,
            &["0001.jpg"],
        ),
        c(
            "images",
            "not an image (text named .png)",
            dataset(
                BOARD,
                RANGES,
                vec![("0001.png", png(64, 48)), ("0002.png", b"hello".to_vec())],
            ),
            Run::Lib("lrfcal::io::Dataset::open(\"ds\")", open_dataset),
            1,
            &["0002.png"],
        ),
        c(
            "images",
            "16-bit PNG (accepted, converted)",
            dataset(
                BOARD,
                RANGES,
                vec![("0001.png", png16(64, 48)), ("0002.png", png16(64, 48))],
            ),
            Run::Lib("lrfcal::io::load_image(each image)", decode_dataset),
            0,
            &[],
        ),
        c(
            "images",
            "palette PNG (accepted, converted)",
            dataset(
                BOARD,
                RANGES,
                vec![
                    ("0001.png", png_palette(64, 48)),
                    ("0002.png", png_palette(64, 48)),
                ],
            ),
            Run::Lib("lrfcal::io::load_image(each image)", decode_dataset),
            0,
            &[],
        ),
        c(
            "images",
            "huge dimensions in the header (100000x100000), refused before allocating",
            dataset(
                BOARD,
                "image,range_mm\n0001.png,1000\n",
                vec![("0001.png", png_huge_header(100_000, 100_000))],
            ),
            Run::Lib("lrfcal::io::load_image(each image)", decode_dataset),
            1,
            &["0001.png", "limit"],
        ),
    ]
}
