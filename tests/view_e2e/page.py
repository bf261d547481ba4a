"""The viewer's page as the browser test sees it: viser GUI elements found by their visible label text
(the GUI contract of ``gsdit view``), driven with real clicks and keys through Selenium."""

import base64
import io
import time

import numpy as np
from PIL import Image
from selenium.webdriver.common.by import By
from selenium.webdriver.common.keys import Keys
from selenium.webdriver.support.ui import WebDriverWait

WAIT = 60.0  # seconds, the bound of every wait


def _lit(text):
    """An XPath string literal for ``text``."""
    return f'"{text}"' if '"' not in text else "concat('" + text.replace("'", "',\"'\",'") + "')"


def wait_for(browser, what, cond, timeout=WAIT):
    """``cond(browser)`` truthy within ``timeout`` seconds, else a TimeoutError naming ``what``."""
    try:
        return WebDriverWait(browser, timeout, poll_frequency=0.05).until(lambda b: cond(b))
    except Exception as e:  # selenium's TimeoutException: say what we waited for
        raise TimeoutError(f"waited {timeout:.0f} s for {what}") from e


def _one(browser, xpath):
    found = browser.find_elements(By.XPATH, xpath)
    return found[0] if found else None


def label(browser, text):
    """The <label> of a labelled viser input (slider, dropdown, number, text, checkbox)."""
    return _one(browser, f"//label[normalize-space()={_lit(text)}]")


def row(browser, text):
    """The GUI row of the input labelled ``text`` (its label and its control)."""
    flex = "ancestor::div[contains(@class,'Flex-root')][1]"
    return _one(browser, f"//label[normalize-space()={_lit(text)}]/{flex}")


def button(browser, text):
    return _one(browser, f"//button[.//span[normalize-space()={_lit(text)}]]")


def image(browser, text="Look through"):
    """The <img> of viser's image panel labelled ``text``."""
    return _one(browser, f"//p[normalize-space()={_lit(text)}]/following-sibling::div//img")


def scene_ready(browser, labels):
    """The viser canvas is there and every label of ``labels`` shows."""
    if not browser.find_elements(By.TAG_NAME, "canvas"):
        return False
    text = browser.find_element(By.TAG_NAME, "body").text
    return all(t in text for t in labels)


def click(browser, text):
    b = wait_for(browser, f"button {text!r}", lambda br: button(br, text))
    browser.execute_script("arguments[0].scrollIntoView({block: 'center'});", b)
    b.click()


def type_into(browser, text, value):
    """Replace the value of the input labelled ``text`` (a slider's number box, a number or a text input)
    by typing, as a user would, then Enter."""
    r = wait_for(browser, f"input {text!r}", lambda br: row(br, text))
    box = [e for e in r.find_elements(By.TAG_NAME, "input") if e.get_attribute("type") != "hidden"][-1]
    browser.execute_script("arguments[0].scrollIntoView({block: 'center'});", box)
    box.click()
    box.send_keys(Keys.CONTROL, "a")
    box.send_keys(str(value))
    box.send_keys(Keys.ENTER)


def set_slider(browser, text, value):
    type_into(browser, text, value)


def choose(browser, text, option):
    """Pick ``option`` in the dropdown labelled ``text``."""
    r = wait_for(browser, f"dropdown {text!r}", lambda br: row(br, text))
    box = r.find_element(By.CSS_SELECTOR, "input[role='combobox'], select")
    browser.execute_script("arguments[0].scrollIntoView({block: 'center'});", box)
    box.click()
    opt = wait_for(
        browser,
        f"option {option!r} of {text!r}",
        lambda br: _one(br, f"//*[@role='option'][normalize-space()={_lit(option)}]"),
    )
    opt.click()
    wait_for(browser, f"{text!r} = {option!r}", lambda br: box.get_attribute("value") == option)


def value(browser, text):
    r = row(browser, text)
    boxes = [e for e in r.find_elements(By.TAG_NAME, "input") if e.get_attribute("type") != "hidden"]
    return boxes[-1].get_attribute("value") if boxes else None


def status(browser):
    """The text of the "Status" element: a labelled input's value, or the page text after "Status"."""
    if label(browser, "Status") is not None:
        v = value(browser, "Status")
        if v is not None:
            return v
    text = browser.find_element(By.TAG_NAME, "body").text
    i = text.rfind("Status")
    return text[i:] if i >= 0 else ""


def image_src(browser, text="Look through"):
    img = image(browser, text)
    return img.get_attribute("src") if img is not None else None


_FETCH = """
const [src, done] = arguments;
fetch(src).then(r => r.arrayBuffer()).then(buf => {
  let s = ''; const b = new Uint8Array(buf);
  for (let i = 0; i < b.length; i += 8192) s += String.fromCharCode.apply(null, b.subarray(i, i + 8192));
  done(btoa(s));
}).catch(e => done('error: ' + e));
"""


def image_bytes(browser, src):
    """The bytes behind an <img> src: a data URL decoded, or a blob:/http URL fetched inside the page."""
    if src.startswith("data:"):
        return base64.b64decode(src.split(",", 1)[1])
    out = browser.execute_async_script(_FETCH, src)
    if out.startswith("error:"):
        raise RuntimeError(f"could not read the image {src}: {out}")
    return base64.b64decode(out)


def read_image(browser, src):
    """The <img> ``src`` decoded as uint8 [H, W, 3]."""
    return np.asarray(Image.open(io.BytesIO(image_bytes(browser, src))).convert("RGB"))


def wait_new_image(browser, old_src, text="Look through", timeout=WAIT):
    """Wait until the image panel shows a src other than ``old_src``; returns (src, seconds waited)."""
    t0 = time.perf_counter()
    src = wait_for(
        browser,
        f"a new {text!r} image",
        lambda br: (s := image_src(br, text)) and s != old_src and s,
        timeout,
    )
    return src, time.perf_counter() - t0
