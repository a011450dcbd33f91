// Checks the math of the generated rustdoc pages the way the KaTeX header renders it
// (docs/katex-header.html: auto-render of $...$ and $$...$$ within one text node, code ignored):
// every span must parse with KaTeX, and no `$` may be left over in a text node (a formula that
// Markdown split, e.g. `_` or `*` paired into <em>, or a line starting with `-`/`+` made a list).
//
//   cargo docs -p fastslow-blr -p fastslow-mpc ...         # see .cargo/config.toml
//   (cd /tmp && npm install katex@0.16.11)                  # once; the only network use
//   NODE_PATH=/tmp/node_modules node docs/tools/check-rustdoc-math.js target/doc/fastslow_mpc
//
// Fixes in the doc comments: `\_` / `\*` for a subscript or star Markdown would pair, `\\,`
// `\\;` `\\{` `\\}` and `\\\\` for TeX's backslash commands that are Markdown escapes.
// `\'` for a prime (rustdoc's smart punctuation would make it a curly quote).
const fs=require('fs'),path=require('path'),katex=require('katex');
const root=process.argv[2]; const files=[];
(function walk(d){for(const f of fs.readdirSync(d)){const p=path.join(d,f);const st=fs.statSync(p);if(st.isDirectory())walk(p);else if(p.endsWith('.html'))files.push(p);}})(root);
const unesc=s=>s.replace(/&lt;/g,'<').replace(/&gt;/g,'>').replace(/&quot;/g,'"').replace(/&#39;/g,"'").replace(/&#x27;/g,"'").replace(/&amp;/g,'&');
let nMath=0,errs=[],broken=[];
for(const f of files){
  if(f.includes('/src/'))continue;
  const s=fs.readFileSync(f,'utf8');
  const body=s.slice(s.indexOf('<body'));
  const toks=body.split(/(<[^>]+>)/);
  let skip=0; const ign=/^<\/?(pre|code|script|style|textarea|noscript)\b/i;
  let texts=[];
  for(const t of toks){
    if(t.startsWith('<')){const m=t.match(ign); if(m){ if(t[1]==='/')skip=Math.max(0,skip-1); else if(!t.endsWith('/>'))skip++;} continue;}
    if(skip||!t.trim())continue; texts.push(unesc(t));
  }
  for(const t of texts){
    // emulate auto-render: $$..$$ display, then $..$ inline, within one text node
    let rest=t; const re=/\$\$([\s\S]+?)\$\$|\$([^$]+?)\$/g; let m; let last=0; let out='';
    while((m=re.exec(t))){ nMath++; const tex=m[1]??m[2]; out+=t.slice(last,m.index); last=re.lastIndex;
      try{katex.renderToString(tex,{displayMode:!!m[1],throwOnError:true});}catch(e){errs.push(path.relative(root,f)+': '+tex.slice(0,80)+' -> '+e.message.split('\n')[0].slice(0,100));}}
    out+=t.slice(last);
    if(out.includes('$')) broken.push(path.relative(root,f)+': '+out.trim().slice(0,100));
  }
}
console.log('math spans',nMath,'errors',errs.length,'unmatched $ in a text node',broken.length);
const uniq=a=>[...new Set(a)];
uniq(errs).slice(0,40).forEach(e=>console.log('ERR',e)); uniq(broken).slice(0,40).forEach(e=>console.log('UNMATCHED',e));
